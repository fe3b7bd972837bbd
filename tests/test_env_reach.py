"""Reach env (Sec. 3.2.1): workspace and success radius, scripted reaching, visibility, servos."""

from __future__ import annotations

import math

import numpy as np
import pytest

from icac.sim_workers.reach import MAX_STEPS, ReachEnv, success_radius

LINKS = (0.16, 0.14, 0.10)
HALF_PI = math.pi / 2


def inverse_kinematics(xy: np.ndarray) -> np.ndarray | None:
    """Joint angles in [-π/2, π/2]^3 putting the gripper centre at ``xy``, or None."""
    l1, l2, l3 = LINKS
    q1 = np.linspace(-HALF_PI, HALF_PI, 721)
    px = np.cos(q1) * xy[0] + np.sin(q1) * xy[1] - l1  # target in link 2's base frame
    py = -np.sin(q1) * xy[0] + np.cos(q1) * xy[1]
    cos3 = (px**2 + py**2 - l2**2 - l3**2) / (2 * l2 * l3)
    with np.errstate(invalid="ignore"):
        for q3 in (np.arccos(cos3), -np.arccos(cos3)):
            q2 = np.arctan2(py, px) - np.arctan2(l3 * np.sin(q3), l2 + l3 * np.cos(q3))
            q2 = np.remainder(q2 + np.pi, 2 * np.pi) - np.pi
            ok = np.flatnonzero((np.abs(q2) <= HALF_PI) & (np.abs(q3) <= HALF_PI))
            if len(ok):
                return np.array([q1[ok[0]], q2[ok[0]], q3[ok[0]]])
    return None


def action_far_from(target: np.ndarray) -> np.ndarray:
    """An action that puts the gripper at a reachable point far from ``target``."""
    candidates = np.array([[0.35, 0.15], [0.35, -0.15], [0.0, 0.3], [0.0, -0.3]])
    far = candidates[np.argmax(np.linalg.norm(candidates - target, axis=1))]
    return inverse_kinematics(far) / HALF_PI


@pytest.fixture(scope="module")
def env() -> ReachEnv:
    made = ReachEnv()
    yield made
    made.close()


def test_reachable_area_matches_an_independent_inverse_kinematics_estimate(env: ReachEnv) -> None:
    rng = np.random.default_rng(0)
    points = rng.uniform(-0.4, 0.4, (3000, 2))
    hits = sum(inverse_kinematics(p) is not None for p in points)
    estimate = hits / len(points) * 0.8**2
    standard_error = 0.8**2 * math.sqrt(hits * (1 - hits / len(points))) / len(points)
    assert abs(env.reachable_area - estimate) < 3 * standard_error + 0.003
    assert 0.32 < env.reachable_area < 0.34


def test_success_disc_is_nine_percent_of_the_reachable_area(env: ReachEnv) -> None:
    assert env.success_radius == pytest.approx(math.sqrt(0.09 * env.reachable_area / math.pi))
    assert math.pi * env.success_radius**2 == pytest.approx(0.09 * env.reachable_area)
    assert success_radius(1.0, 0.25) == pytest.approx(math.sqrt(0.25 / math.pi))


def test_training_targets_are_reachable(env: ReachEnv) -> None:
    for seed in range(15):
        _, info = env.reset(seed=seed)
        assert inverse_kinematics(info["target"]) is not None


def test_moving_to_the_target_succeeds_in_one_step(env: ReachEnv) -> None:
    for seed in range(5):
        _, info = env.reset(seed=seed)
        action = inverse_kinematics(info["target"]) / HALF_PI
        _, reward, terminated, truncated, info = env.step(action)
        assert reward == 10.0 and terminated and not truncated
        assert info["success"] and info["distance"] < 0.005


def test_reaching_elsewhere_fails_with_minus_distance_or_zero() -> None:
    for mode in ("dense", "sparse"):
        env = ReachEnv(reward_mode=mode)
        _, info = env.reset(seed=3)
        _, reward, terminated, _, info = env.step(action_far_from(info["target"]))
        assert not terminated and not info["success"]
        assert info["distance"] > env.success_radius
        assert reward == (pytest.approx(-info["distance"]) if mode == "dense" else 0.0)
        env.close()


def test_actions_map_to_joint_targets_and_the_arm_settles(env: ReachEnv) -> None:
    env.reset(seed=0)
    for action in ([1, -1, 1], [-1, 1, -1], [0.3, -0.2, 0.9]):
        _, _, _, _, info = env.step(np.array(action, dtype=np.float32))
        np.testing.assert_allclose(info["joint_pos"], np.array(action) * HALF_PI, atol=1e-3)


def test_episode_truncates_after_ten_steps(env: ReachEnv) -> None:
    _, info = env.reset(seed=4)
    away = action_far_from(info["target"])
    for step in range(1, MAX_STEPS + 1):
        _, _, terminated, truncated, _ = env.step(away)
        assert not terminated and truncated == (step == MAX_STEPS)


def red_pixels(image: np.ndarray) -> np.ndarray:
    """Mask of the target's red pixels in an RGB image."""
    rgb = image.astype(int)
    return (rgb[..., 0] > 150) & (rgb[..., 1] < 80) & (rgb[..., 2] < 80)


def red_centroid(image: np.ndarray) -> np.ndarray:
    rows, cols = np.nonzero(red_pixels(image))
    assert len(rows) >= 4, "the red target must be visible"
    return np.array([cols.mean(), rows.mean()])


def test_red_pixel_centroid_follows_the_target(env: ReachEnv) -> None:
    seen = []
    for i in range(6):
        obs, info = env.reset(options={"eval_target": i})
        seen.append((info["target"], red_centroid(obs)))
    (xy0, px0) = seen[0]
    for xy, px in seen[1:]:
        # top view: image right = +x, image up = +y; camera 1.05 m up, target top at 0.04 m
        metres_per_image = 2 * (1.05 - 0.04) * math.tan(math.radians(45 / 2))
        expected = np.array([xy[0] - xy0[0], -(xy[1] - xy0[1])]) * 84 / metres_per_image
        np.testing.assert_allclose(px - px0, expected, atol=2.0)


def test_target_covers_enough_pixels_for_the_autoencoder_at_48x48() -> None:
    # a 2 cm target (2x2 pixels here) was never encoded by the CAE (docs/results.md)
    small = ReachEnv(image_size=(48, 48))
    counts = [red_pixels(small.reset(seed=s)[0]).sum() for s in range(7)]
    small.close()
    assert np.median(counts) >= 20, counts  # the arm above can hide part of it: the median
