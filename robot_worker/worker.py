"""The robot worker's loop: the self-learning cycle's episodes, sent through the shared runtime.

Everything else (joining, policies, the durable outbox, acks, resends) is the WorkerRuntime.
The policy switches only between episodes; the learner sends test trials to sim workers only.
"""

from __future__ import annotations

import logging

from icac.agent.actor_core import ActorCore
from icac.robot_worker.cycle import CycleRunner
from icac.services.worker_runtime import StopFn, WorkerRuntime

log = logging.getLogger(__name__)


def run_robot_worker(
    runtime: WorkerRuntime,
    runner: CycleRunner,
    actor: ActorCore,
    should_stop: StopFn,
    episodes: int | None = None,
) -> int:
    """Learning episodes until ``episodes`` (None: until stopped); returns how many were sent.

    Raises InterruptedError when stopped inside an episode (the caller stops the robot).
    """
    runtime.fetch_policy(should_stop)
    log.info("policy %d loaded; starting the self-learning cycle", actor.version)

    def learner_present() -> bool:
        runtime.pump()
        return runtime.learner_present

    sent = 0
    while not should_stop() and (episodes is None or sent < episodes):
        runtime.ready_to_act(should_stop)  # transport.sync (no test trials come to a robot)
        runtime.refresh_policy()
        episode = runner.episode(
            lambda obs: actor.act(obs, runner.rng, explore=True), learner_present, should_stop
        )
        seq = runtime.submit(episode, truncated=not episode.terminated, should_stop=should_stop)
        sent += 1
        log.info("episode %d sent (%d unacked, kept on disk)", seq, runtime.unacked)
        runtime.publish_stats()
    if not runtime.drain(should_stop, timeout_s=10.0):
        log.warning(
            "%d episodes not acked yet: kept in the outbox for the next start", runtime.unacked
        )
    return sent
