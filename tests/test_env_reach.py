"""Reach env (Sec. 3.2.1): workspace and success radius, scripted reaching, visibility, servos."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from icac.sim_workers.gl import mujoco
from icac.sim_workers.reach import MAX_STEPS, ReachEnv, success_radius, target_mask

HALF_PI = math.pi / 2


def action_for(env: ReachEnv, xy: np.ndarray) -> np.ndarray:
    """The action whose joint targets put the gripper centre on a target at ``xy``."""
    return env.arm.inverse_kinematics(np.asarray(xy) - env.workspace.base_xy) / HALF_PI


def action_far_from(env: ReachEnv, target: np.ndarray) -> np.ndarray:
    """An action that puts the gripper at a reachable point far from ``target``."""
    candidates = np.array([[0.35, 0.15], [0.35, -0.15], [0.1, 0.3], [0.1, -0.3]])
    far = candidates[np.argmax(np.linalg.norm(candidates - target, axis=1))]
    return action_for(env, far)


def target_clearance(env: ReachEnv) -> float:
    """Nearest a target's axis may come to the yaw axis: base radius + target radius (m)."""
    return float(env.model.geom("base").size[0] + env.model.geom("target").size[0])


def gripper_positions(env: ReachEnv, joints: np.ndarray) -> np.ndarray:
    """MuJoCo's forward kinematics: the gripper centre (x, y, z) for each row of ``joints``."""
    data = mujoco.MjData(env.model)
    site = env.model.site("gripper_centre").id
    tips = np.empty((len(joints), 3))
    for i, q in enumerate(joints):
        data.qpos[:] = q
        mujoco.mj_kinematics(env.model, data)
        tips[i] = data.site_xpos[site]
    return tips


def joint_lattice(n: int) -> np.ndarray:
    """[n³, 3]: every joint in [-π/2, π/2] at n evenly spaced angles, all combinations."""
    q = np.linspace(-HALF_PI, HALF_PI, n)
    return np.stack([g.ravel() for g in np.meshgrid(q, q, q, indexing="ij")], axis=1)


@pytest.fixture(scope="module")
def env() -> ReachEnv:
    made = ReachEnv()
    yield made
    made.close()


def test_reachable_area_matches_forward_kinematics_on_a_joint_lattice(env: ReachEnv) -> None:
    # joint 1 at 0: the tips of a (q2, q3) lattice in the arm's plane; those at the target
    # centre's height span the reachable radii, swept over joint 1's half turn
    q = np.linspace(-HALF_PI, HALF_PI, 301)
    q2, q3 = (g.ravel() for g in np.meshgrid(q, q, indexing="ij"))
    tips = gripper_positions(env, np.stack([np.zeros_like(q2), q2, q3], axis=1))
    level = tips[np.abs(tips[:, 2] - env.model.body("target").pos[2]) < 2e-3]
    radii = level[level[:, 0] > 0, 0]
    clearance = target_clearance(env)
    estimate = math.pi / 2 * (radii.max() ** 2 - clearance**2)
    assert radii.min() < clearance  # the reachable band starts inside the clearance
    assert abs(env.reachable_area - estimate) < 0.004
    assert 0.21 < env.reachable_area < 0.23


def test_a_target_has_one_arm_configuration(env: ReachEnv) -> None:
    # every joint configuration of a lattice that brings the gripper within 2 cm of a target
    # lies near the inverse kinematics' solution: no second arm pose (the planar arm had a
    # continuum); targets near the sides (x < 0.1) are left out (docs/environments.md)
    joints = joint_lattice(61)
    tips = gripper_positions(env, joints)
    checked = 0
    for target in env.eval_targets.positions:
        if target[0] < 0.1:
            continue
        centre = np.array([*target, env.model.body("target").pos[2]])
        close = joints[np.linalg.norm(tips - centre, axis=1) < 0.02]
        solution = action_for(env, target) * HALF_PI
        assert len(close) > 0
        assert np.max(np.abs(close - solution)) < math.radians(30), target
        checked += 1
    assert checked >= 10


def test_five_side_targets_have_a_second_pose_that_hits_them(env: ReachEnv) -> None:
    # the folded pose (upper arm steeply down, forearm back past the base, the base turned far
    # from the target) hits the success disc of held-out targets 0, 9, 12, 17 and 18 only
    # (docs/environments.md); the other fifteen have one mode
    joints = joint_lattice(41)
    tips = gripper_positions(env, joints)
    height = env.model.body("target").pos[2]
    two_modes = []
    for i, target in enumerate(env.eval_targets.positions):
        hits = joints[
            np.linalg.norm(tips - np.array([*target, height]), axis=1) < env.success_radius
        ]
        heading = math.atan2(*(target - env.workspace.base_xy)[::-1])
        away = hits[np.abs(hits[:, 0] - heading) > math.radians(120)]
        assert len(hits) > 0
        if len(away):
            two_modes.append(i)
            assert np.all(away[:, 1] <= -math.radians(40))  # the upper arm points steeply down
    assert two_modes == [0, 9, 12, 17, 18]


def test_success_disc_is_nine_percent_of_the_reachable_area(env: ReachEnv) -> None:
    assert env.success_radius == pytest.approx(math.sqrt(0.09 * env.reachable_area / math.pi))
    assert math.pi * env.success_radius**2 == pytest.approx(0.09 * env.reachable_area)
    assert success_radius(1.0, 0.25) == pytest.approx(math.sqrt(0.25 / math.pi))


def test_training_targets_are_reachable_in_front_of_the_base(env: ReachEnv) -> None:
    clearance = target_clearance(env)
    for seed in range(15):
        _, info = env.reset(seed=seed)
        assert env.arm.inverse_kinematics(info["target"]) is not None
        assert info["target"][0] >= 0 and np.linalg.norm(info["target"]) >= clearance


def test_aim_stretches_toward_targets_it_cannot_reach(env: ReachEnv) -> None:
    _, info = env.reset(seed=0)
    q, ok = env.arm.aim(info["target"])
    assert ok and np.array_equal(q, env.arm.inverse_kinematics(info["target"]))
    far = np.array([0.0, 2.0 * (env.arm.upper + env.arm.fore)])  # straight left, past full stretch
    q, ok = env.arm.aim(far)
    assert not ok and env.arm.inverse_kinematics(far) is None
    assert q[0] == pytest.approx(math.pi / 2) and q[2] == pytest.approx(-math.pi / 2)  # straight
    q, ok = env.arm.aim(np.array([-0.1, 0.0]))  # behind the base: the yaw is past its limit
    assert not ok and q[0] == pytest.approx(math.pi)


def test_moving_to_the_target_succeeds_in_one_step(env: ReachEnv) -> None:
    for seed in range(5):
        _, info = env.reset(seed=seed)
        _, reward, terminated, truncated, info = env.step(action_for(env, info["target"]))
        assert reward == 10.0 and terminated and not truncated
        assert info["success"] and info["distance"] < 0.005


def test_reaching_elsewhere_fails_with_minus_distance_or_zero() -> None:
    for mode in ("dense", "sparse"):
        env = ReachEnv(reward_mode=mode)
        _, info = env.reset(seed=3)
        _, reward, terminated, _, info = env.step(action_far_from(env, info["target"]))
        assert not terminated and not info["success"]
        assert info["distance"] > env.success_radius
        assert reward == (pytest.approx(-info["distance"]) if mode == "dense" else 0.0)
        env.close()


def test_distance_is_measured_to_the_target_centre_in_three_dimensions(env: ReachEnv) -> None:
    _, info = env.reset(seed=2)
    above = replace(env.arm, drop=env.arm.drop - 0.1)  # the same arm, aiming 10 cm higher
    _, reward, terminated, _, info = env.step(above.inverse_kinematics(info["target"]) / HALF_PI)
    assert info["distance"] == pytest.approx(0.1, abs=1e-3)
    assert not terminated and reward == pytest.approx(-0.1, abs=1e-3)


def test_actions_map_to_joint_targets_and_the_arm_settles(env: ReachEnv) -> None:
    env.reset(seed=0)
    for action in ([1, -1, 1], [-1, 1, -1], [0.3, -0.2, 0.9]):
        _, _, _, _, info = env.step(np.array(action, dtype=np.float32))
        np.testing.assert_allclose(info["joint_pos"], np.array(action) * HALF_PI, atol=1e-3)


def test_episode_truncates_after_ten_steps(env: ReachEnv) -> None:
    _, info = env.reset(seed=4)
    away = action_far_from(env, info["target"])
    for step in range(1, MAX_STEPS + 1):
        _, _, terminated, truncated, _ = env.step(away)
        assert not terminated and truncated == (step == MAX_STEPS)


def red_centroid(image: np.ndarray) -> np.ndarray:
    rows, cols = np.nonzero(target_mask(image))
    assert len(rows) >= 4, "the red target must be visible"
    return np.array([cols.mean(), rows.mean()])


def test_red_pixel_centroid_follows_the_target(env: ReachEnv) -> None:
    seen = []
    for i in range(6):
        obs, info = env.reset(options={"eval_target": i})
        seen.append((info["target"], red_centroid(obs)))
    (xy0, px0) = seen[0]
    for xy, px in seen[1:]:
        # top view: image right = +x, image up = +y; camera 1.10 m up, target top at 0.04 m
        metres_per_image = 2 * (1.10 - 0.04) * math.tan(math.radians(45 / 2))
        expected = np.array([xy[0] - xy0[0], -(xy[1] - xy0[1])]) * 84 / metres_per_image
        np.testing.assert_allclose(px - px0, expected, atol=2.0)


def test_target_covers_enough_pixels_for_the_autoencoder_at_48x48() -> None:
    # a 2 cm target (2x2 pixels here) was never encoded by the CAE (docs/results.md)
    small = ReachEnv(image_size=(48, 48))
    counts = [target_mask(small.reset(seed=s)[0]).sum() for s in range(7)]
    small.close()
    assert np.median(counts) >= 20, counts  # the arm above can hide part of it: the median


def arm_mask(image: np.ndarray) -> np.ndarray:
    """The arm's blue-grey links (more blue than red; the table is the other way round)."""
    return image[..., 2].astype(int) > image[..., 0].astype(int) + 10


def test_the_scene_mirrored_across_the_x_axis_is_the_image_flipped_by_rows(env: ReachEnv) -> None:
    # what `augment.mirror_axis` "rows" with signs (-1, 1, 1) relies on (agent/augment.py)
    rng = np.random.default_rng(0)
    for _ in range(8):
        xy, action = env.sample_target(rng), rng.uniform(-1, 1, 3)
        seen = []
        for sign in (1, -1):
            env.reset(seed=0)
            env.data.mocap_pos[0, :2] = [xy[0], sign * xy[1]]
            mujoco.mj_forward(env.model, env.data)
            obs, reward, _, _, info = env.step(action * np.array([sign, 1, 1]))
            seen.append((obs, reward, info["distance"]))
        (obs, reward, distance), (twin, twin_reward, twin_distance) = seen
        flipped = twin[::-1]
        np.testing.assert_array_equal(target_mask(flipped), target_mask(obs))
        np.testing.assert_array_equal(arm_mask(flipped), arm_mask(obs))
        assert arm_mask(obs).sum() > 0
        # the table's per-vertex shading is not mirror-symmetric: up to 18 of 255 levels
        assert np.abs(flipped.astype(int) - obs.astype(int)).max() <= 20
        assert (twin_reward, twin_distance) == pytest.approx((reward, distance))
