"""The in-process loop: actor core and learner core wired by function calls (no Zenoh).

This is the reference for tests and for measuring what distribution costs: act with exploration,
score and store the episode, train as the rate limiter allows, refresh the actor, evaluate.
"""

from __future__ import annotations

import copy
from collections import deque
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from icac.agent.actor_core import ActorCore
from icac.agent.episode import Episode
from icac.agent.learner_core import LearnerCore


def rollout(
    env: gym.Env,
    actor: ActorCore,
    rng: np.random.Generator,
    explore: bool,
    options: dict[str, Any] | None = None,
    seed: int | None = None,
) -> Episode:
    """Run one episode until terminated or truncated; rewards are the env's (extrinsic)."""
    obs, _ = env.reset(seed=seed, options=options)
    frames, actions, rewards = [obs], [], []
    terminated = success = False
    while True:
        action = actor.act(obs, rng, explore)
        obs, reward, terminated, truncated, info = env.step(action)
        frames.append(obs)
        actions.append(action)
        rewards.append(reward)
        success = bool(info.get("success", False))
        if terminated or truncated:
            break
    return Episode(
        obs=np.stack(frames).astype(np.uint8),
        actions=np.stack(actions).astype(np.float32),
        rewards=np.asarray(rewards, dtype=np.float32),
        terminated=bool(terminated),
        success=success,
        policy_version=max(actor.version, 0),
    )


def evaluate(
    env: gym.Env, actor: ActorCore, rng: np.random.Generator, episodes: int
) -> dict[str, Any]:
    """Sec. 3.2.1 test trial: the policy mean (no exploration) on the env's held-out targets.

    The mean return and success rate, and the return per target in order ("returns", as the
    distributed learner's eval lines hold them).
    """
    runs = [rollout(env, actor, rng, False, {"eval_target": i}) for i in range(episodes)]
    returns = [float(ep.rewards.sum()) for ep in runs]
    return {
        "mean_return": float(np.mean(returns)),
        "success_rate": float(np.mean([ep.success for ep in runs])),
        "returns": returns,
    }


def random_return(env: gym.Env, rng: np.random.Generator, repeats: int) -> float:
    """Mean return of uniform random actions over `repeats` passes of the held-out targets."""
    action_shape = env.action_space.shape
    returns = []
    for _ in range(repeats):
        for i in range(env.unwrapped.num_eval_targets):
            env.reset(options={"eval_target": i})
            total, done = 0.0, False
            while not done:
                action = rng.uniform(-1, 1, action_shape).astype(np.float32)
                _, r, terminated, truncated, _ = env.step(action)
                total, done = total + float(r), terminated or truncated
            returns.append(total)
    return float(np.mean(returns))


def run_in_process(
    env: gym.Env,
    learner: LearnerCore,
    actor: ActorCore,
    episodes: int,
    rng: np.random.Generator,
    *,
    eval_every: int = 250,
    eval_episodes: int = 20,
    policy_lag: int = 0,
    on_record: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Train for `episodes` episodes; every `eval_every` of them, evaluate. Returns metric records.

    Records are {"kind": "episode", ...} per training episode (with Deep ICAC's "itm_nodes"
    after ingesting it, as the learner's lines have) and {"kind": "eval", ...} per test trial;
    `on_record` is called with each record as it is made. With `policy_lag` L > 0 each training
    episode is acted with the policy of L updates before the learner's latest, as the
    distributed system's workers act (its policy lag), and records its "policy_lag"; test
    trials use the latest policy, as the learner pins it.
    """
    if policy_lag < 0:
        raise ValueError(f"policy_lag must be 0 or more, got {policy_lag}")
    records: list[dict[str, Any]] = []
    policies = deque([learner.policy_snapshot()], maxlen=policy_lag + 1)
    actor.load(policies[0])
    tester = copy.deepcopy(actor) if policy_lag else actor
    seed = int(rng.integers(2**31))  # seeds the env once; later resets continue its stream

    def train_step() -> dict[str, float]:
        metrics = learner.train_step()
        if policy_lag:
            policies.append(learner.policy_snapshot())
        return metrics

    for e in range(1, episodes + 1):
        episode = rollout(env, actor, rng, explore=True, seed=seed if e == 1 else None)
        while not learner.can_insert(episode.length) and learner.can_train():
            train_step()
        lag = {"policy_lag": learner.updates - episode.policy_version} if policy_lag else {}
        scored = learner.ingest(episode)
        nodes = learner.map_size()  # after the episode is scored
        metrics: dict[str, float] = {}
        while learner.can_train():
            metrics = train_step()
        if metrics:
            actor.load(policies[0] if policy_lag else learner.policy_snapshot())
        record = {
            "kind": "episode",
            "episode": e,
            "return_ext": float(episode.rewards.sum()),
            "return_int": float(scored.rewards_int.sum()),
            "length": episode.length,
            "success": episode.success,
            "action_at_bound": episode.action_at_bound(),
            "joints_at_bound": episode.joints_at_bound(),
            "updates": learner.updates,
            **lag,
            **nodes,
            **metrics,
        }
        new = [record]
        if e % eval_every == 0:
            if policy_lag:
                tester.load(policies[-1])
            result = evaluate(env, tester, rng, eval_episodes)
            new.append({"kind": "eval", "episode": e, "updates": learner.updates, **result})
        for r in new:
            records.append(r)
            if on_record is not None:
                on_record(r)
    return records
