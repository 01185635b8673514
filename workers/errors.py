"""Domain errors shared by the pure packages.

Every error carries ``path``: where in the scenario the culprit lives, as a tuple such as
``("targets", 3, "position")``. The job layer turns it into the contract's error object and the
API into a 4xx body, so a caller can point at the offending field without parsing prose.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence


def point(xy: Iterable[float]) -> str:
    """A position as messages write it everywhere (API, CLI, job errors): a list, ``[410, 400]``;
    ids are quoted with ``!r`` (``'T3'``)."""
    return "[" + ", ".join(f"{float(c):g}" for c in xy) + "]"


def issues_message(issues: Sequence[Mapping[str, object]], limit: int = 10) -> str:
    """``path: msg`` of the first ``limit`` validation issues (``loc`` from the request root),
    ``; `` separated: the one wording of invalid input in the API, the CLI and job errors."""

    def where(loc: object) -> str:
        return ".".join(map(str, loc)) if isinstance(loc, list | tuple) and loc else "body"

    text = "; ".join(f"{where(e.get('loc'))}: {e.get('msg', '')}" for e in issues[:limit])
    more = len(issues) - limit
    return text + (f"; and {more} more" if more > 0 else "")


class MissionError(ValueError):
    """Base of every error the planner or the solvers raise on bad or infeasible input.
    Messages quote ids (``'T3'``) and write positions as lists (`point`)."""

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

    def __init__(
        self,
        message: str,
        path: tuple[str | int, ...] = (),
        errors: list[dict[str, object]] | None = None,
    ) -> None:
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

    def __init__(
        self, message: str, path: tuple[str | int, ...] = (), proven: bool = False
    ) -> None:
        super().__init__(message, path)
        self.proven = proven


def timeout_message(seconds: float | None) -> str:
    """How every layer words a job stopped at its time limit (code ``timeout``)."""
    return "job exceeded its timeout" + ("" if seconds is None else f" of {seconds:g} s")


class DeadlineExceededError(MissionError):
    """A job ran past its time limit (``DRIFTFLEET_JOB_TIMEOUT_S``): it stops, not retried."""

    code = "timeout"
