"""Mirror augmentation of sampled minibatches (agent/augment.py, `augment`)."""

from __future__ import annotations

import numpy as np
import pytest
from test_cacla import make_batch
from test_cores import OBS, cfg_for, episode

from icac.agent.augment import mirror_batch
from icac.agent.config import AugmentConfig
from icac.agent.learner_core import LearnerCore
from icac.agent.replay import Batch

SIGNS = (-1, 1)


def test_mirror_off_returns_the_batch_and_draws_nothing() -> None:
    rng = np.random.default_rng(1)
    state = rng.bit_generator.state
    batch = make_batch(8)
    assert mirror_batch(batch, AugmentConfig(mirror_action_signs=SIGNS), 0, rng) is batch
    assert rng.bit_generator.state == state  # runs without it keep their random streams


@pytest.mark.parametrize(("axis", "image_axis"), [("rows", 1), ("cols", 2)])
def test_mirror_flips_both_frames_and_the_signed_action_components(
    axis: str, image_axis: int
) -> None:
    batch = make_batch(6)
    cfg = AugmentConfig(mirror_prob=1.0, mirror_axis=axis, mirror_action_signs=SIGNS)
    out = mirror_batch(batch, cfg, 0, np.random.default_rng(0))
    np.testing.assert_array_equal(out.obs, np.flip(batch.obs, axis=image_axis))
    np.testing.assert_array_equal(out.next_obs, np.flip(batch.next_obs, axis=image_axis))
    np.testing.assert_array_equal(out.actions, batch.actions * np.array(SIGNS, np.float32))
    np.testing.assert_array_equal(out.rewards, batch.rewards)
    np.testing.assert_array_equal(out.indices, batch.indices)
    assert batch.obs is not out.obs  # the sampled batch is not written to


def test_mirror_waits_for_its_first_update() -> None:
    batch = make_batch(8)
    cfg = AugmentConfig(mirror_prob=1.0, mirror_from_updates=5, mirror_action_signs=SIGNS)
    rng = np.random.default_rng(3)
    state = rng.bit_generator.state
    assert mirror_batch(batch, cfg, 4, rng) is batch
    assert rng.bit_generator.state == state
    out = mirror_batch(batch, cfg, 5, rng)
    np.testing.assert_array_equal(out.obs, batch.obs[:, ::-1])


def test_mirror_prob_mirrors_that_share_of_transitions_each_as_a_whole() -> None:
    batch = make_batch(400)
    cfg = AugmentConfig(mirror_prob=0.5, mirror_action_signs=SIGNS)
    out = mirror_batch(batch, cfg, 0, np.random.default_rng(2))
    turned = out.actions[:, 0] != batch.actions[:, 0]
    assert 150 < turned.sum() < 250
    np.testing.assert_array_equal(out.obs[turned], batch.obs[turned][:, ::-1])
    np.testing.assert_array_equal(out.next_obs[turned], batch.next_obs[turned][:, ::-1])
    np.testing.assert_array_equal(out.obs[~turned], batch.obs[~turned])
    np.testing.assert_array_equal(out.actions[:, 1], batch.actions[:, 1])


def test_learner_trains_on_the_mirrored_minibatch() -> None:
    seen: dict[float, Batch] = {}
    for prob in (0.0, 1.0):
        cfg = cfg_for("cacla")
        cfg.augment = AugmentConfig(mirror_prob=prob, mirror_action_signs=SIGNS)
        learner = LearnerCore(cfg, OBS, len(SIGNS))
        for seed in range(4):
            learner.ingest(episode(seed))
        update = learner.algo.update

        def record(batch: Batch, prob: float = prob, update=update):
            seen[prob] = batch
            return update(batch)

        learner.algo.update = record
        learner.train_step()
    plain, mirrored = seen[0.0], seen[1.0]
    np.testing.assert_array_equal(mirrored.indices, plain.indices)  # drawn before the mirror
    np.testing.assert_array_equal(mirrored.obs, plain.obs[:, ::-1])
    np.testing.assert_array_equal(mirrored.actions[:, 0], -plain.actions[:, 0])


def test_learner_rejects_signs_that_do_not_fit_the_action() -> None:
    cfg = cfg_for("icac")
    cfg.augment = AugmentConfig(mirror_prob=0.5, mirror_action_signs=(-1, 1, 1))
    with pytest.raises(ValueError, match="mirror_action_signs has 3 signs but the action has 2"):
        LearnerCore(cfg, OBS, len(SIGNS))
