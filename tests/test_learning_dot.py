"""The Dot env; Deep CACLA and Deep ICAC (dense rewards) learn it in the in-process loop."""

from __future__ import annotations

import time
from collections.abc import Iterator

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

from icac.agent.actor_core import ActorCore
from icac.agent.learner_core import LearnerCore
from icac.agent.loop import random_return, run_in_process
from icac.agent.presets import image_hw, preset
from icac.sim_workers.dot import EVAL_MARGIN, DotEnv, eval_targets
from icac.sim_workers.registration import ENV_IDS, register_envs


def test_dot_env_passes_the_gymnasium_checker() -> None:
    check_env(DotEnv(), skip_render_check=True)
    register_envs()
    env = gym.make(ENV_IDS["dot"], reward_mode="sparse")
    assert env.unwrapped.reward_mode == "sparse"
    assert env.observation_space.shape == (*image_hw("tiny", "dot"), 3)


def test_dot_training_targets_avoid_the_held_out_ones() -> None:
    env, held_out = DotEnv(), eval_targets()
    env.reset(seed=0)
    targets = np.stack([env.reset()[0] is not None and env._target for _ in range(2000)])
    gaps = np.linalg.norm(targets[:, None] - held_out[None], axis=-1)
    assert gaps.min() > EVAL_MARGIN
    for i in (0, 19):
        env.reset(options={"eval_target": i})
        np.testing.assert_array_equal(env._target, held_out[i])
    with pytest.raises(ValueError, match="eval_target"):
        env.reset(options={"eval_target": 20})


def test_dot_rewards_success_and_truncation() -> None:
    for mode, miss in (("dense", -1.0), ("sparse", 0.0)):
        env = DotEnv(reward_mode=mode)
        env.reset(seed=0, options={"eval_target": 3})
        target = eval_targets()[3]
        far = np.clip(target + np.array([1.0, 0.0]) * -np.sign(target[0]), -1, 1).astype(np.float32)
        for step in range(1, 6):
            obs, r, term, trunc, info = env.step(far)
            expected = miss * info["distance"] if mode == "dense" else 0.0
            assert r == pytest.approx(expected) and not term and trunc == (step == 5)
        env.reset(options={"eval_target": 3})
        obs, r, term, trunc, info = env.step(target.astype(np.float32))
        assert (r, term, trunc, info["success"]) == (10.0, True, False, True)
        assert obs.dtype == np.uint8 and obs[..., 0].max() > 200 and obs[..., 1].max() > 200


@pytest.fixture
def one_thread() -> Iterator[None]:
    """Tiny convs gain nothing from a second thread, and lose much when the CPUs are shared."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def test_in_process_hook_sees_every_record_as_it_is_made() -> None:
    cfg = preset("tiny", "dot")
    env = DotEnv()
    obs_shape = env.observation_space.shape
    learner = LearnerCore(cfg, obs_shape, 2)
    actor = ActorCore(cfg, obs_shape, 2, env.action_scale_deg)
    seen: list[tuple[str, int, int]] = []
    records = run_in_process(
        env, learner, actor, 6, np.random.default_rng(0), eval_every=3, eval_episodes=2,
        on_record=lambda r: seen.append((r["kind"], r["episode"], learner.updates)),
    )  # fmt: skip
    assert [(r["kind"], r["episode"], r["updates"]) for r in records] == seen
    kinds = [(kind, episode) for kind, episode, _ in seen]
    assert kinds == [("episode", 1), ("episode", 2), ("episode", 3), ("eval", 3),
                     ("episode", 4), ("episode", 5), ("episode", 6), ("eval", 6)]  # fmt: skip
    shares = [r["action_at_bound"] for r in records if r["kind"] == "episode"]
    assert len(shares) == 6 and all(0.0 <= x <= 1.0 for x in shares)
    per_joint = [r["joints_at_bound"] for r in records if r["kind"] == "episode"]
    assert [len(j) for j in per_joint] == [2] * 6
    assert [sum(j) / 2 for j in per_joint] == pytest.approx(shares)


def train_and_test(algo: str, mode: str, seed: int) -> list[float]:
    """400 training episodes in process; the mean returns of the 4 test trials (every 100)."""
    cfg = preset("tiny", "dot")
    cfg.algo, cfg.seed = algo, seed
    env = DotEnv(reward_mode=mode)
    obs_shape = env.observation_space.shape
    learner = LearnerCore(cfg, obs_shape, 2)
    actor = ActorCore(cfg, obs_shape, 2, env.action_scale_deg)
    rng = np.random.default_rng(seed)
    records = run_in_process(env, learner, actor, 400, rng, eval_every=100, eval_episodes=20)
    assert sum(r["kind"] == "episode" for r in records) == 400
    return [r["mean_return"] for r in records if r["kind"] == "eval"]


@pytest.mark.slow
@pytest.mark.usefixtures("one_thread")
@pytest.mark.parametrize(("algo", "mode"), [("cacla", "dense"), ("icac", "dense")])
def test_learns_dot(algo: str, mode: str) -> None:
    """Two seeds: at least one learns (last two test trials > random + 3), both beat random.

    Within 400 episodes learning is seed-dependent, and which seeds take off changes with the
    CPU's rounding (AVX2 vs AVX-512): φ's ReLU units die in the first updates, and how many
    survive decides it (docs/results.md). A broken update learns on neither seed.
    """
    baseline = random_return(DotEnv(reward_mode=mode), np.random.default_rng(1), repeats=5)
    start = time.perf_counter()
    finals = []
    for seed in (0, 1):
        evals = train_and_test(algo, mode, seed)
        assert len(evals) == 4
        finals.append(float(np.mean(evals[2:])))  # the last two test trials
        print(f"{algo}/{mode} seed {seed}: random {baseline:.2f}, evals {evals}")
    print(f"{algo}/{mode}: {time.perf_counter() - start:.0f} s")
    assert max(finals) > baseline + 3.0
    assert np.mean(finals) > baseline + 1.0
