"""The task-assignment problem of Bai et al. (2019), eqs. (2)-(4), as validated arrays.

Node numbering follows the paper: targets are nodes ``0..n-1`` and vehicle start positions
are nodes ``n..n+m-1``. Only columns for targets are stored because no route ever *enters* a
vehicle's start (routes are open: eq. (2) sums legs that end at targets).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from driftfleet.workers.errors import AssignmentError


def _frozen(array: np.ndarray) -> np.ndarray:
    # A private read-only copy keeps the frozen dataclass honest: callers cannot mutate the
    # matrices behind a solver's back, and solvers cannot corrupt the caller's arrays.
    out = np.array(array, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class Problem:
    """One assignment instance: travel times, demands, capabilities and the radio network.

    Parameters
    ----------
    times : numpy.ndarray
        ``(P, n + m, n)`` float64 travel times in seconds, one slice per speed profile.
        ``times[p, i, j]`` is the time from node ``i`` (target ``i`` or vehicle ``i - n``'s
        start) to target ``j``. ``np.inf`` marks an unreachable pair; the diagonal of the
        target block must be 0.
    target_ids, vehicle_ids : tuple of str
        Identifiers of the ``n`` targets and ``m`` vehicles, unique.
    demands : tuple of tuple of str
        Per target, the capabilities it demands, each at most once (may be empty).
    capabilities : tuple of str
        Per vehicle, its one capability.
    profiles : numpy.ndarray
        ``(m,)`` ints: vehicle ``k`` travels with ``times[profiles[k]]``.
    vehicle_positions : numpy.ndarray
        ``(m, 2)`` metres, used only for DTAA's communication graph.
    communication_range : float or None
        Radio range in metres; ``None`` means every vehicle hears every other.

    Raises
    ------
    AssignmentError
        On any inconsistent shape or value; ``path`` points at the culprit in the scenario.
    """

    times: np.ndarray
    target_ids: tuple[str, ...]
    vehicle_ids: tuple[str, ...]
    demands: tuple[tuple[str, ...], ...]
    capabilities: tuple[str, ...]
    profiles: np.ndarray
    vehicle_positions: np.ndarray
    communication_range: float | None = None

    def __post_init__(self) -> None:
        target_ids = tuple(str(t) for t in self.target_ids)
        vehicle_ids = tuple(str(v) for v in self.vehicle_ids)
        demands = tuple(tuple(str(c) for c in d) for d in self.demands)
        capabilities = tuple(str(c) for c in self.capabilities)
        n, m = len(target_ids), len(vehicle_ids)
        if m == 0:
            raise AssignmentError("at least one vehicle is required", ("vehicles",))
        _check_unique(target_ids, "targets")
        _check_unique(vehicle_ids, "vehicles")
        if len(demands) != n:
            raise AssignmentError(f"{len(demands)} demand lists for {n} targets", ("targets",))
        for i, demand in enumerate(demands):
            for j, cap in enumerate(demand):
                if cap in demand[:j]:
                    raise AssignmentError(
                        f"target {target_ids[i]} demands capability {cap!r} twice",
                        ("targets", i, "demands", j),
                    )
        if len(capabilities) != m:
            raise AssignmentError(
                f"{len(capabilities)} capabilities for {m} vehicles", ("vehicles",)
            )

        times = np.asarray(self.times, dtype=np.float64)
        if times.ndim == 2:
            times = times[None]
        if times.ndim != 3 or times.shape[1:] != (n + m, n) or times.shape[0] < 1:
            raise AssignmentError(
                f"times must have shape (P, {n + m}, {n}), got {np.shape(self.times)}",
                ("cost_matrix", "times"),
            )
        if np.isnan(times).any() or (times < 0).any():
            bad = np.argwhere(np.isnan(times) | (times < 0))[0]
            raise AssignmentError(
                f"travel time {times[tuple(bad)]} from node {bad[1]} to target {bad[2]} "
                f"(profile {bad[0]}) is not a non-negative number",
                ("cost_matrix", "times", int(bad[1]), int(bad[2])),
            )
        diag = times[:, np.arange(n), np.arange(n)]
        if (diag != 0).any():
            p, i = np.argwhere(diag != 0)[0]
            raise AssignmentError(
                f"time from target {target_ids[i]} to itself must be 0, got {diag[p, i]}",
                ("cost_matrix", "times", int(i), int(i)),
            )

        profiles = np.asarray(self.profiles)
        if profiles.shape != (m,) or not np.issubdtype(profiles.dtype, np.integer):
            raise AssignmentError(
                f"profiles must be {m} integers, got {self.profiles!r}", ("vehicles",)
            )
        bad_profile = np.flatnonzero((profiles < 0) | (profiles >= times.shape[0]))
        if bad_profile.size:
            k = int(bad_profile[0])
            raise AssignmentError(
                f"vehicle {vehicle_ids[k]} uses profile {profiles[k]} but times has "
                f"{times.shape[0]} profiles",
                ("vehicles", k, "speed"),
            )

        positions = np.asarray(self.vehicle_positions, dtype=np.float64)
        if positions.shape != (m, 2):
            raise AssignmentError(
                f"vehicle_positions must have shape ({m}, 2), got {positions.shape}",
                ("vehicles",),
            )
        if not np.isfinite(positions).all():
            k = int(np.argwhere(~np.isfinite(positions))[0, 0])
            raise AssignmentError(
                f"vehicle {vehicle_ids[k]} has a non-finite position",
                ("vehicles", k, "position"),
            )
        rng = self.communication_range
        if rng is not None:
            rng = float(rng)
            if not np.isfinite(rng) or rng <= 0:
                raise AssignmentError(
                    f"communication_range must be a positive number, got {rng}",
                    ("communication_range",),
                )

        for name, value in (
            ("target_ids", target_ids),
            ("vehicle_ids", vehicle_ids),
            ("demands", demands),
            ("capabilities", capabilities),
            ("times", _frozen(times)),
            ("profiles", _frozen(profiles.astype(np.int64))),
            ("vehicle_positions", _frozen(positions)),
            ("communication_range", rng),
        ):
            object.__setattr__(self, name, value)

    @property
    def n_targets(self) -> int:
        """Number of targets ``n``."""
        return len(self.target_ids)

    @property
    def n_vehicles(self) -> int:
        """Number of vehicles ``m``."""
        return len(self.vehicle_ids)

    def vehicle_node(self, k: int) -> int:
        """Row of ``times`` holding vehicle ``k``'s start position."""
        return self.n_targets + k


def _check_unique(ids: tuple[str, ...], what: str) -> None:
    seen: dict[str, int] = {}
    for i, ident in enumerate(ids):
        if ident in seen:
            raise AssignmentError(
                f"{what[:-1]} id {ident!r} is used twice (indices {seen[ident]} and {i})",
                (what, i, "id"),
            )
        seen[ident] = i
