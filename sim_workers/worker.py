"""The sim worker's cycle: act in a MuJoCo (or Dot) env, send episodes, run test trials.

Everything else (joining, policies, acks, resends) is the shared WorkerRuntime.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import gymnasium as gym
import numpy as np

from icac.agent.actor_core import ActorCore
from icac.agent.episode import Episode
from icac.agent.loop import rollout
from icac.protocol.messages import EvalRequestMsg
from icac.services.config import RunConfig
from icac.services.worker_runtime import StopFn, WorkerRuntime, eval_returns

log = logging.getLogger(__name__)


def worker_rng(cfg: RunConfig, worker_id: str, first_seq: int = 0) -> np.random.Generator:
    """Exploration and env seeds: distinct per worker, reproducible per (run seed, worker id).

    A worker that joins a run holding its episodes up to ``first_seq`` (a resumed or extended run)
    gets a stream of its own for that start, so its targets and noise do not repeat the first
    start's; a worker new to the run (``first_seq`` 0) gets the run's stream.
    """
    key = [cfg.agent.seed, *worker_id.encode(), *([first_seq] if first_seq else [])]
    return np.random.default_rng(key)


def run_sim_worker(
    runtime: WorkerRuntime,
    cfg: RunConfig,
    env: gym.Env,
    actor: ActorCore,
    should_stop: StopFn,
    episodes: int | None = None,
    stats_every: int = 10,
    on_episode: Callable[[Episode, int], None] | None = None,
) -> int:
    """Train-time episodes until ``episodes`` (None: until stopped); returns how many were sent.

    ``on_episode(episode, policy_version)`` sees each sent episode (the optional Rerun view).
    """
    rng = worker_rng(cfg, runtime.worker_id, runtime.next_seq)
    runtime.fetch_policy(should_stop)
    log.info("policy %d loaded; acting", actor.version)
    seed: int | None = int(rng.integers(2**31))
    sent = 0
    while not should_stop() and (episodes is None or sent < episodes):
        request = runtime.next_eval()
        if request is not None:
            run_trial(runtime, cfg, env, request, rng)
            continue
        if not runtime.ready_to_act(should_stop):  # transport.sync: a test trial came first
            continue
        runtime.refresh_policy()
        episode = rollout(env, actor, rng, explore=True, seed=seed)
        seed = None  # seed the env once; later resets continue its stream
        runtime.submit(episode, truncated=not episode.terminated, should_stop=should_stop)
        if on_episode is not None:
            on_episode(episode, actor.version)
        sent += 1
        if sent % stats_every == 0:
            runtime.publish_stats()
    runtime.publish_stats()
    if not runtime.drain(should_stop, timeout_s=30.0):
        log.warning("stopping with %d episodes not acked by the learner", runtime.unacked)
    return sent


def run_trial(
    runtime: WorkerRuntime,
    cfg: RunConfig,
    env: gym.Env,
    request: EvalRequestMsg,
    rng: np.random.Generator,
) -> None:
    """One test trial: the named policy version, no exploration, one episode per held-out target."""
    assert runtime.actor is not None
    snapshot = runtime.policy_for(request.policy_version)
    if snapshot is None:
        log.warning(
            "policy %d for test trial %d is not available", request.policy_version, request.eval_id
        )
        return
    actor = ActorCore(
        cfg.agent, cfg.obs_shape, env.action_space.shape[0], env.unwrapped.action_scale_deg
    )
    actor.load(snapshot)
    runs = [rollout(env, actor, rng, False, {"eval_target": int(t)}) for t in request.targets]
    returns, successes = eval_returns(runs)
    runtime.send_eval_result(request, returns, successes)
    log.info(
        "test trial %d: policy %d mean return %.2f",
        request.eval_id,
        request.policy_version,
        float(np.mean(returns)),
    )
