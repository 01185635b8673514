"""RQ worker classes that shut down promptly.

RQ's workers listen for commands on a pub/sub thread that blocks up to 60 s per poll, and with
current redis-py the unsubscribe does not wake it, so every worker exit (burst end, SIGTERM)
stalls for up to a minute. Polling every second costs nothing measurable and makes a worker
stop within about a second.
"""

from __future__ import annotations

from rq import SimpleWorker, Worker

PUBSUB_POLL_S = 1.0


class _PromptPubSub:
    def subscribe(self) -> None:  # same as rq's, with a short poll
        self.log.info("Worker %s: subscribing to channel %s", self.name, self.pubsub_channel_name)
        self.pubsub = self.connection.pubsub()
        self.pubsub.subscribe(**{self.pubsub_channel_name: self.handle_payload})
        self.pubsub_thread = self.pubsub.run_in_thread(
            sleep_time=PUBSUB_POLL_S, daemon=True, exception_handler=self._pubsub_exception_handler
        )


class PromptWorker(_PromptPubSub, Worker):  # type: ignore[misc]
    """rq.Worker (a forked work-horse per job) that exits promptly."""


class PromptSimpleWorker(_PromptPubSub, SimpleWorker):  # type: ignore[misc]
    """rq.SimpleWorker (jobs in the worker's own process) that exits promptly."""
