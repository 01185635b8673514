"""Cancel flags: a job answered ``canceled`` stays canceled, wherever it runs.

RQ's own cancel takes a job off its queue, and its stop command kills a running work-horse,
but neither covers the moment between: a worker that has already dequeued the job and not yet
started it (or is starting it) runs it to the end, and RQ then records it finished. So the
API sets ``driftfleet:<queue>:canceled:<id>`` *before* it answers a DELETE; the job's view
reads canceled whenever the flag exists (a result is never served), and the job itself checks
the flag before it starts and at every progress report, and stops.
"""

from __future__ import annotations

from typing import Any


class JobCanceledError(Exception):
    """Raised inside a job's progress report once the job is canceled."""


def cancel_key(queue: str, job_id: str) -> str:
    """The Redis key of a job's cancel flag."""
    return f"driftfleet:{queue}:canceled:{job_id}"


def is_canceled(connection: Any, queue: str, job_id: str) -> bool:
    """Whether the API canceled the job (one EXISTS)."""
    return bool(connection.exists(cancel_key(queue, job_id)))
