"""Proportional PER sampler and the frames-stored-once replay ring."""

from __future__ import annotations

import numpy as np
import pytest

from icac.agent.replay import PrioritizedSampler, ReplayBuffer, beta_schedule

OBS_SHAPE = (4, 5, 3)


def _episode(first: int, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frames filled with first, first + 1, ...; actions and rewards encode the step too."""
    obs = np.empty((steps + 1, *OBS_SHAPE), dtype=np.uint8)
    for t in range(steps + 1):
        obs[t] = (first + t) % 256
    actions = np.stack([np.arange(first, first + steps), -np.arange(first, first + steps)], 1)
    rewards = np.arange(first, first + steps) / 10.0
    return obs, actions.astype(np.float32), rewards.astype(np.float32)


# ---------------------------------------------------------------- sampler


def test_sampling_frequencies_follow_p_alpha() -> None:
    alpha = 0.6
    sampler = PrioritizedSampler(capacity=6, alpha=alpha)
    slots = sampler.add(5)
    td = np.array([0.1, 0.5, 1.0, 2.0, 4.0])
    sampler.update(slots, td)
    rng = np.random.default_rng(0)
    counts = np.zeros(6)
    draws = 0
    for _ in range(400):
        idx, _ = sampler.sample(50, beta=0.4, rng=rng)
        np.add.at(counts, idx, 1)
        draws += len(idx)
    assert counts[5] == 0  # never-written slot
    p = (td + 1e-6) ** alpha
    expected = draws * p / p.sum()
    chi2 = ((counts[:5] - expected) ** 2 / expected).sum()
    assert chi2 < 20.5  # χ²(4) 99.96 % quantile; stratification makes it much smaller in practice


def test_is_weights_exact() -> None:
    sampler = PrioritizedSampler(capacity=8, alpha=0.7)
    slots = sampler.add(4)
    td = np.array([0.2, 1.0, 3.0, 0.05])
    sampler.update(slots, td)
    beta = 0.4
    idx, w = sampler.sample(64, beta, np.random.default_rng(1))
    assert idx.dtype == np.int64 and w.dtype == np.float32
    p = (td + 1e-6) ** 0.7
    prob = p / p.sum()
    n = 4
    full = (n * prob) ** -beta
    np.testing.assert_allclose(w, full[idx] / full.max(), rtol=1e-6)
    assert set(idx.tolist()) == {0, 1, 2, 3}  # the largest weight belongs to the rarest item
    np.testing.assert_allclose(w[idx == 3], 1.0, rtol=1e-6)


def test_new_items_get_max_priority() -> None:
    sampler = PrioritizedSampler(capacity=4, alpha=1.0, eps=1e-6)
    first = sampler.add(2)
    sampler.update(first, np.array([3.0, 0.5]))
    new = sampler.add(1)
    idx, _ = sampler.sample(3000, beta=1.0, rng=np.random.default_rng(2))
    freq = np.bincount(idx, minlength=4) / len(idx)
    total = 3.0 + 0.5 + 3.0 + 3e-6  # the new item has the max raw p seen, 3.0 + ε
    assert freq[new[0]] == pytest.approx(3.000001 / total, abs=0.01)
    assert freq[first[1]] == pytest.approx(0.500001 / total, abs=0.01)


def test_disable_excludes_from_sampling_count_and_min() -> None:
    sampler = PrioritizedSampler(capacity=4, alpha=1.0)
    slots = sampler.add(4)
    sampler.update(slots, np.array([1.0, 1.0, 1.0, 0.01]))
    sampler.disable(np.array([3]))
    assert len(sampler) == 3
    idx, w = sampler.sample(200, beta=1.0, rng=np.random.default_rng(3))
    assert 3 not in idx
    np.testing.assert_allclose(w, 1.0, rtol=1e-6)  # the tiny disabled priority is not the min
    sampler.update(np.array([3]), np.array([5.0]))  # a disabled slot stays disabled
    assert len(sampler) == 3


def test_ring_wraps_and_empty_raises() -> None:
    sampler = PrioritizedSampler(capacity=5)
    with pytest.raises(ValueError, match="empty"):
        sampler.sample(4, 0.4, np.random.default_rng(0))
    np.testing.assert_array_equal(sampler.add(3), [0, 1, 2])
    np.testing.assert_array_equal(sampler.add(4), [3, 4, 0, 1])
    np.testing.assert_array_equal(sampler.add(1), [2])
    assert len(sampler) == 5
    with pytest.raises(ValueError):
        sampler.add(6)


def test_sampler_state_round_trip() -> None:
    a = PrioritizedSampler(capacity=10)
    a.update(a.add(7), np.linspace(0.1, 2.0, 7))
    a.disable(np.array([2]))
    b = PrioritizedSampler(capacity=10)
    b.load_state_dict(a.state_dict())
    ia, wa = a.sample(32, 0.5, np.random.default_rng(5))
    ib, wb = b.sample(32, 0.5, np.random.default_rng(5))
    np.testing.assert_array_equal(ia, ib)
    np.testing.assert_array_equal(wa, wb)
    np.testing.assert_array_equal(a.add(2), b.add(2))
    with pytest.raises(ValueError, match="capacity"):
        PrioritizedSampler(capacity=11).load_state_dict(a.state_dict())


def test_beta_schedule() -> None:
    assert beta_schedule(0.4, 0, 100) == pytest.approx(0.4)
    assert beta_schedule(0.4, 50, 100) == pytest.approx(0.7)
    assert beta_schedule(0.4, 100, 100) == pytest.approx(1.0)
    assert beta_schedule(0.4, 10_000, 100) == 1.0


# ---------------------------------------------------------------- replay buffer


def test_sampled_frames_are_the_episode_states() -> None:
    buffer = ReplayBuffer(capacity=32, obs_shape=OBS_SHAPE, action_dim=2)
    for first, steps in ((0, 5), (100, 7)):
        obs, actions, rewards = _episode(first, steps)
        bonuses = rewards / 2 if first else None  # the first episode has none (zeros)
        slots = buffer.add_episode(obs, actions, rewards, False, bonuses)
        assert len(slots) == steps
    assert len(buffer) == 12
    batch = buffer.sample(64, beta=0.4, rng=np.random.default_rng(0))
    step_values = batch.actions[:, 0]  # action 0 encodes first + t
    np.testing.assert_array_equal(batch.obs[:, 0, 0, 0], step_values)
    np.testing.assert_array_equal(batch.next_obs[:, 0, 0, 0], step_values + 1)
    np.testing.assert_allclose(batch.rewards, step_values / 10.0, rtol=1e-6)
    np.testing.assert_allclose(batch.bonuses, (step_values >= 100) * step_values / 20, rtol=1e-6)
    assert batch.obs.dtype == np.uint8 and batch.obs.shape == (64, *OBS_SHAPE)
    assert batch.actions.dtype == np.float32 and batch.dones.dtype == np.float32
    last_frames = {5, 107}
    assert not last_frames & set(batch.obs[:, 0, 0, 0].tolist())  # final frames are not transitions


def test_start_step_marks_follow_their_episode_and_are_cleared_on_overwrite() -> None:
    buffer = ReplayBuffer(capacity=10, obs_shape=OBS_SHAPE, action_dim=2)
    buffer.add_episode(*_episode(0, 4), terminated=False, uniform=True)
    buffer.add_episode(*_episode(50, 4), terminated=False)
    batch = buffer.sample(128, beta=0.4, rng=np.random.default_rng(2))
    np.testing.assert_array_equal(batch.uniform, batch.actions[:, 0] < 50)
    assert batch.uniform.dtype == bool and batch.uniform.any() and not batch.uniform.all()
    buffer.add_episode(*_episode(100, 4), terminated=False)  # slots 0-4 again: the first episode
    batch = buffer.sample(128, beta=0.4, rng=np.random.default_rng(3))
    assert set(batch.actions[:, 0].tolist()) == {50, 51, 52, 53, 100, 101, 102, 103}
    assert not batch.uniform.any()


def test_dones_only_on_terminated_last_transition() -> None:
    buffer = ReplayBuffer(capacity=16, obs_shape=OBS_SHAPE, action_dim=2)
    buffer.add_episode(*_episode(0, 3), terminated=True)
    buffer.add_episode(*_episode(50, 3), terminated=False)
    batch = buffer.sample(128, beta=0.4, rng=np.random.default_rng(1))
    step = batch.actions[:, 0]
    np.testing.assert_array_equal(batch.dones, (step == 2).astype(np.float32))
    assert set(step.tolist()) == {0, 1, 2, 50, 51, 52}


def test_storage_holds_capacity_frames() -> None:
    capacity, shape = 1000, (84, 84, 3)
    buffer = ReplayBuffer(capacity=capacity, obs_shape=shape, action_dim=4)
    frame_bytes = capacity * int(np.prod(shape))
    assert frame_bytes <= buffer.nbytes < frame_bytes * 1.01


def test_wrap_around_keeps_next_frames() -> None:
    buffer = ReplayBuffer(capacity=10, obs_shape=OBS_SHAPE, action_dim=2)
    rng = np.random.default_rng(2)
    first = 0
    for steps in (3, 4, 2, 5, 3, 6):  # 4 + 5 + 3 + 6 + 4 + 7 frames: wraps several times
        buffer.add_episode(*_episode(first, steps), terminated=False)
        batch = buffer.sample(50, beta=0.4, rng=rng)
        step = batch.actions[:, 0]
        np.testing.assert_array_equal(batch.obs[:, 0, 0, 0], step % 256)
        np.testing.assert_array_equal(batch.next_obs[:, 0, 0, 0], (step + 1) % 256)
        first += 20
    # Last two episodes: frames 80..83 went to slots 8, 9, 0, 1, then 100..106 to slots 2..8.
    # Slot 8 (transition 80) is gone; 81 -> 82 (slots 9 -> 0) and 82 -> 83 (0 -> 1) survive.
    assert set(batch.actions[:, 0].tolist()) == {81, 82, 100, 101, 102, 103, 104, 105}


def test_add_episode_validation() -> None:
    buffer = ReplayBuffer(capacity=6, obs_shape=OBS_SHAPE, action_dim=2)
    obs, actions, rewards = _episode(0, 3)
    with pytest.raises(ValueError, match="uint8"):
        buffer.add_episode(obs.astype(np.float32), actions, rewards, True)
    with pytest.raises(ValueError, match="actions"):
        buffer.add_episode(obs, actions[:2], rewards, True)
    with pytest.raises(ValueError, match="rewards"):
        buffer.add_episode(obs, actions, rewards[:, None], True)
    with pytest.raises(ValueError, match="finite"):
        buffer.add_episode(obs, np.full_like(actions, np.nan), rewards, True)
    with pytest.raises(ValueError, match="bonuses"):
        buffer.add_episode(obs, actions, rewards, True, rewards[:2])
    with pytest.raises(ValueError, match="bonuses"):
        buffer.add_episode(obs, actions, rewards, True, np.full_like(rewards, np.inf))
    with pytest.raises(ValueError, match="capacity"):
        buffer.add_episode(*_episode(0, 6), True)
    assert len(buffer) == 0


def test_replay_state_round_trip_after_re_adding_episodes() -> None:
    episodes = [(_episode(10 * k, 3 + k % 3), k % 2 == 0) for k in range(6)]

    def filled() -> ReplayBuffer:
        buffer = ReplayBuffer(capacity=16, obs_shape=OBS_SHAPE, action_dim=2)
        for (obs, actions, rewards), terminated in episodes:
            buffer.add_episode(obs, actions, rewards, terminated)
        return buffer

    original = filled()
    rng = np.random.default_rng(3)
    for _ in range(5):
        batch = original.sample(8, beta=0.5, rng=rng)
        original.update_priorities(batch.indices, rng.normal(size=8))
    restored = filled()
    restored.load_state_dict(original.state_dict())
    a = original.sample(32, beta=0.6, rng=np.random.default_rng(9))
    b = restored.sample(32, beta=0.6, rng=np.random.default_rng(9))
    for name in ("indices", "weights", "obs", "actions", "rewards", "next_obs", "dones"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    fresh = filled().sample(32, beta=0.6, rng=np.random.default_rng(9))
    assert not np.array_equal(fresh.weights, a.weights)  # the priorities really were restored
