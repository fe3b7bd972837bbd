"""The in-process loop's policy lag: training episodes acted with an older policy, as the
distributed workers act; test trials on the latest one, as the learner pins it."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from icac.agent import loop
from icac.agent.actor_core import ActorCore
from icac.agent.learner_core import LearnerCore
from icac.agent.presets import preset
from icac.sim_workers.dot import DotEnv


def run(
    lag: int, episodes: int, monkeypatch: pytest.MonkeyPatch | None = None
) -> tuple[list[dict[str, Any]], list[tuple[int, int]]]:
    """`episodes` tiny-Dot episodes (two test trials); the records, and per test trial the
    testing actor's policy version and the learner's updates then."""
    cfg = preset("tiny", "dot")
    cfg.rate.min_size = 4  # train from the first episodes on: one update per transition
    env = DotEnv()
    learner = LearnerCore(cfg, env.observation_space.shape, 2)
    actor = ActorCore(cfg, env.observation_space.shape, 2, env.action_scale_deg)
    tested: list[tuple[int, int]] = []
    if monkeypatch is not None:
        evaluate = loop.evaluate

        def seen(env_: DotEnv, tester: ActorCore, rng: np.random.Generator, n: int) -> dict:
            tested.append((tester.version, learner.updates))
            return evaluate(env_, tester, rng, n)

        monkeypatch.setattr(loop, "evaluate", seen)
    records = loop.run_in_process(
        env, learner, actor, episodes, np.random.default_rng(0),
        eval_every=episodes // 2, eval_episodes=2, policy_lag=lag,
    )  # fmt: skip
    return records, tested


def test_a_lagged_run_acts_with_the_policy_lag_updates_old_and_tests_the_latest(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    records, tested = run(3, 12, monkeypatch)
    episodes = [r for r in records if r["kind"] == "episode"]
    lags = [r["policy_lag"] for r in episodes]
    assert lags[0] == 0  # the first episode: no update yet
    # the updates done before an episode was stored, less the ones its acting policy had seen
    stored = [0] + [r["updates"] for r in episodes[:-1]]
    assert all(lag == min(3, done) for lag, done in zip(lags, stored, strict=True)), lags
    assert max(lags) == 3
    assert tested and all(version == updates > 3 for version, updates in tested), tested


def test_no_lag_acts_with_the_latest_policy_and_logs_no_lag(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    records, tested = run(0, 6, monkeypatch)
    assert not any("policy_lag" in r for r in records)
    assert all(version == updates > 0 for version, updates in tested), tested


def test_a_lag_below_zero_is_refused() -> None:
    with pytest.raises(ValueError, match="policy_lag must be 0 or more"):
        run(-1, 2)
