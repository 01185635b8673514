"""Domain errors shared by the pure packages.

Every error carries ``path``: where in the scenario the culprit lives, as a tuple such as
``("targets", 3, "position")``. The job layer turns it into the contract's error object and the
API into a 4xx body, so a caller can point at the offending field without parsing prose.
"""

from __future__ import annotations


class MissionError(ValueError):
    """Base of every error the planner or the solvers raise on bad or infeasible input."""

    code = "invalid_input"

    def __init__(self, message: str, path: tuple[str | int, ...] = ()) -> None:
        super().__init__(message)
        self.message = message
        self.path = tuple(path)

    def to_dict(self) -> dict[str, object]:
        return {"code": self.code, "message": self.message, "path": list(self.path)}

    def in_request(self) -> MissionError:
        """This error with ``path`` relative to the job request (``scenario.targets.3``
        rather than ``targets.3``), as jobs, the API and the CLI report it."""
        if self.path and self.path[0] not in ("scenario", "options", "algorithm", "seed"):
            self.path = ("scenario", *self.path)
        return self


class InvalidInputError(MissionError):
    """The request breaks the wire contract (a wrong type, a missing field, a limit...);
    ``errors`` lists every culprit as ``{"loc", "msg", "type"}``."""

    code = "invalid_input"

    def __init__(self, message: str, path: tuple[str | int, ...] = (),
                 errors: list[dict[str, object]] | None = None) -> None:
        super().__init__(message, path)
        self.errors = errors or []


class PlanningError(MissionError):
    """The scenario cannot be path-planned (position outside the region, in an obstacle...)."""

    code = "planning_error"


class UnreachableError(MissionError):
    """A demand that no vehicle of the needed capability can reach (through obstacles or
    against the current, or because a caller-given cost matrix says so)."""

    code = "unreachable"


class AssignmentError(MissionError):
    """The assignment problem is ill-posed or infeasible (missing capability, disconnected
    communication network, instance too large for the exact solver...)."""

    code = "assignment_error"


class InfeasibleError(MissionError):
    """No assignment the solver could find meets the vehicles' endurances; the message names
    the targets that could not be served and the capability that should have served them.
    ``proven`` is true when no assignment exists at all (not just none the solver found)."""

    code = "infeasible"

    def __init__(self, message: str, path: tuple[str | int, ...] = (),
                 proven: bool = False) -> None:
        super().__init__(message, path)
        self.proven = proven
