"""Local predictors, learning progress (Eq. 9), r_int (Eq. 10) and annealing (Eq. 11)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from icac.agent.config import IntrinsicConfig, ITMConfig
from icac.agent.intrinsic import IntrinsicMotivation, LocalPredictor, learning_progress


def _episode(rng: np.random.Generator, steps: int, phi_dim: int = 16, action_dim: int = 2):
    phis = np.cumsum(rng.normal(scale=2.0, size=(steps + 1, phi_dim)), axis=0).astype(np.float32)
    actions = rng.uniform(-1.0, 1.0, size=(steps, action_dim)).astype(np.float32)
    return phis, actions


def test_learning_progress_on_hand_built_errors() -> None:
    errors = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    # μ = 2, T = 3: ⟨e⟩_t = (5 + 6) / 2, ⟨e⟩_{t−T} = (2 + 3) / 2.
    assert learning_progress(errors, mu=2, lag=3) == pytest.approx(3.0)
    # μ = 3, T = 1: (4 + 5 + 6) / 3 − (3 + 4 + 5) / 3 = 1; falling errors give the same |.|.
    assert learning_progress(errors, mu=3, lag=1) == pytest.approx(1.0)
    assert learning_progress(errors[::-1], mu=3, lag=1) == pytest.approx(1.0)
    assert learning_progress(errors[:4], mu=2, lag=3) == 0.0  # fewer than μ + T predictions


def test_predictor_error_is_measured_before_the_step() -> None:
    torch_state = torch.random.get_rng_state()
    p = LocalPredictor(phi_dim=4, action_dim=2, hidden=20, lr=1e-2, seed=7)
    assert torch.equal(torch.random.get_rng_state(), torch_state)  # init uses its own generator
    twin = LocalPredictor(phi_dim=4, action_dim=2, hidden=20, lr=1e-2, seed=7)
    other = LocalPredictor(phi_dim=4, action_dim=2, hidden=20, lr=1e-2, seed=8)
    assert all(torch.equal(a, b) for a, b in zip(p.parameters(), twin.parameters(), strict=True))
    assert not torch.equal(p.net[0].weight, other.net[0].weight)
    phi, a, target = np.ones(4), np.array([0.5, -0.5]), np.full(4, 2.0)
    with torch.no_grad():
        before = float(torch.linalg.norm(p(torch.ones(4), torch.tensor([0.5, -0.5])) - 2.0))
    first = p.error_and_train(phi, a, target)
    assert first == pytest.approx(before, rel=1e-6)
    errors = [p.error_and_train(phi, a, target) for _ in range(200)]
    assert errors[-1] < 0.1 * first  # online Adam fits the fixed transition


def test_reward_pipeline_with_designed_errors(monkeypatch: pytest.MonkeyPatch) -> None:
    errors = iter([5.0, 9.0, 4.0, 1.0, 2.0, 2.0, 2.0])
    calls = []

    def fake_error_and_train(self, phi, a, phi_next) -> float:
        calls.append((phi.copy(), a.copy(), phi_next.copy()))
        return next(errors)

    monkeypatch.setattr(LocalPredictor, "error_and_train", fake_error_and_train)
    im = IntrinsicMotivation(
        IntrinsicConfig(window_mu=2, lag_T=1),
        ITMConfig(e_max=100.0),
        phi_dim=2,
        action_dim=1,
        seed=0,
    )
    phis = np.array([[0, 0], [10, 0], [0, 1], [0, 1], [0, 1], [0, 1]], dtype=np.float32)
    actions = np.arange(5, dtype=np.float32)[:, None]
    # Node 0 (0, 0) wins t = 0, 2, 3, 4; node 1 (10, 0) wins t = 1; e_per = 0, 0, 1, 1, 1.
    # Node 0's errors 5 | 5 4 | 5 4 1 → LP |2.5 − 4.5| = 2 | 4 1 2 → LP |1.5 − 2.5| = 1.
    # r_raw = 0, 0, 1, 3, 2 → running min–max: 0 (max == min), 0, 1/1, 3/3, 2/3.
    r = im.episode_rewards(phis, actions)
    assert r.dtype == np.float32
    np.testing.assert_allclose(r, [0, 0, 1, 1, 2 / 3], rtol=1e-6)
    for t, (phi, a, phi_next) in enumerate(calls):
        np.testing.assert_array_equal(phi, phis[t])
        np.testing.assert_array_equal(a, actions[t])
        np.testing.assert_array_equal(phi_next, phis[t + 1])
    assert set(im.predictors) == {0, 1}
    # The normaliser's range (0, 3) persists: node 0's errors 1 2 2 → LP 0.5, then 2 2 2 → LP 0.
    r = im.episode_rewards(np.array([[0, 1]] * 3, dtype=np.float32), np.zeros((2, 1), np.float32))
    np.testing.assert_allclose(r, [1.5 / 3, 1 / 3], rtol=1e-6)


def test_rewards_lie_in_unit_interval() -> None:
    im = IntrinsicMotivation(IntrinsicConfig(), ITMConfig(), phi_dim=16, action_dim=2, seed=1)
    rng = np.random.default_rng(0)
    rewards = np.concatenate([im.episode_rewards(*_episode(rng, 20)) for _ in range(3)])
    assert rewards.shape == (60,) and rewards.dtype == np.float32
    assert rewards.min() >= 0.0 and rewards.max() <= 1.0
    assert rewards.max() == 1.0 and im.num_nodes > 2  # the map grew and the range is used


def test_predictors_are_deleted_with_their_nodes() -> None:
    im = IntrinsicMotivation(
        IntrinsicConfig(), ITMConfig(e_max=1.0), phi_dim=2, action_dim=1, seed=0
    )
    im.episode_rewards(
        np.array([[0, 0], [10, 0], [10, 0.2]], np.float32), np.zeros((2, 1), np.float32)
    )
    assert set(im.predictors) == {0, 1}
    # As in test_itm: C = (0, −3) and D = (3, 0) join A = (0, 0); then (0.5, 1) has n = A, n' = D,
    # D lies in the Thales sphere through A and B, edge AB goes and B (id 1) is deleted.
    im.episode_rewards(
        np.array([[0, -3], [3, 0], [0.5, 1]], np.float32), np.zeros((2, 1), np.float32)
    )
    np.testing.assert_array_equal(im.itm.ids, [0, 2, 3])
    assert set(im.predictors) == {0}
    assert im.num_nodes == 3


@pytest.mark.parametrize("unit", ["transition", "episode", "step"])
def test_annealing(unit: str) -> None:
    im = IntrinsicMotivation(
        IntrinsicConfig(decay_D=0.1, decay_unit=unit), ITMConfig(), phi_dim=2, action_dim=1, seed=0
    )
    first = im.anneal(np.array([1.0, 0.0, 0.0]), np.ones(3))
    second = im.anneal(np.array([0.0, 0.5]), np.ones(2))
    assert first.dtype == np.float32
    if unit == "transition":  # t = 0, 1, 2 then 3, 4
        np.testing.assert_allclose(first, [2.0, 1 / 1.1, 1 / 1.2], rtol=1e-6)
        np.testing.assert_allclose(second, [1 / 1.3, 0.5 + 1 / 1.4], rtol=1e-6)
    elif unit == "episode":  # t = 0 for the first episode, 1 for the second
        np.testing.assert_allclose(first, [2.0, 1.0, 1.0], rtol=1e-6)
        np.testing.assert_allclose(second, [1 / 1.1, 0.5 + 1 / 1.1], rtol=1e-6)
    else:  # t = 1, 2, 3 then 1, 2 again: Alg. 1's step in the episode
        np.testing.assert_allclose(first, [1 + 1 / 1.1, 1 / 1.2, 1 / 1.3], rtol=1e-6)
        np.testing.assert_allclose(second, [1 / 1.1, 0.5 + 1 / 1.2], rtol=1e-6)


def test_scale_multiplies_only_the_intrinsic_term() -> None:
    im = IntrinsicMotivation(
        IntrinsicConfig(decay_D=0.1, scale=5.0), ITMConfig(), phi_dim=2, action_dim=1, seed=0
    )
    r = im.anneal(np.array([10.0, 0.0]), np.array([0.2, 1.0]))
    np.testing.assert_allclose(r, [10.0 + 5 * 0.2 / 1.1, 5 / 1.2], rtol=1e-6)


def test_state_round_trip_gives_identical_future_rewards() -> None:
    cfg, itm_cfg = IntrinsicConfig(window_mu=3, lag_T=2), ITMConfig(e_max=4.0)
    original = IntrinsicMotivation(cfg, itm_cfg, phi_dim=16, action_dim=2, seed=3)
    rng = np.random.default_rng(4)
    episodes = [_episode(rng, 15) for _ in range(4)]
    for phis, actions in episodes[:2]:
        original.anneal(np.zeros(15), original.episode_rewards(phis, actions))
    state = original.state_dict()
    expected = [original.anneal(np.zeros(15), original.episode_rewards(*ep)) for ep in episodes[2:]]
    restored = IntrinsicMotivation(cfg, itm_cfg, phi_dim=16, action_dim=2, seed=3)
    restored.load_state_dict(state)  # the original trained on after the save: no aliasing
    got = [restored.anneal(np.zeros(15), restored.episode_rewards(*ep)) for ep in episodes[2:]]
    for e, g in zip(expected, got, strict=True):
        np.testing.assert_array_equal(e, g)
    assert expected[0].max() > 0.0
    np.testing.assert_array_equal(restored.itm.nodes, original.itm.nodes)


def test_episode_validation() -> None:
    im = IntrinsicMotivation(IntrinsicConfig(), ITMConfig(), phi_dim=4, action_dim=2, seed=0)
    with pytest.raises(ValueError, match="T\\+1"):
        im.episode_rewards(np.zeros((3, 4)), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="finite"):
        im.episode_rewards(np.full((3, 4), np.inf), np.zeros((2, 2)))
