"""env.action_room: joint limits inside the action box, joint = clip((1 + r)·a, −1, 1)·limit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from icac.services.config import EnvConfig
from icac.sim_workers.dot import DotEnv
from icac.sim_workers.grasp import SHOULDER_LIMIT, GraspEnv
from icac.sim_workers.make import make_env
from icac.sim_workers.reach import JOINT_LIMIT, ReachEnv

ACTIONS = np.array([[0.0, 0.3, -0.5], [0.8, -0.8, 1.0], [-1.0, 0.95, 0.79], [2.0, -3.0, 0.1]])


@pytest.mark.parametrize("room", [0.0, 0.25, 1.0])
def test_reach_commands_the_joints_at_the_scaled_and_clipped_action(room: float) -> None:
    env = ReachEnv(reward_mode="sparse", image_size=(16, 16), action_room=room)
    env.reset(seed=0)
    for action in ACTIONS:
        env.step(action)
        expected = np.clip((1 + room) * np.clip(action, -1, 1), -1, 1) * JOINT_LIMIT
        np.testing.assert_array_equal(env.data.ctrl, expected)
    np.testing.assert_allclose(env.action_scale_deg, np.full(3, 90 * (1 + room)))
    env.close()


def test_without_room_the_joint_targets_are_the_paper_s_a_times_the_limit() -> None:
    env = ReachEnv(image_size=(16, 16))
    env.reset(seed=0)
    env.step(ACTIONS[0])
    np.testing.assert_array_equal(env.data.ctrl, ACTIONS[0] * (math.pi / 2))
    env.close()


def test_with_room_the_arm_reaches_its_limit_before_the_edge_of_the_box() -> None:
    edge, inside = ReachEnv(image_size=(16, 16)), ReachEnv(image_size=(16, 16), action_room=0.25)
    edge.reset(seed=3)
    inside.reset(seed=3)
    far = np.array([1.0, -1.0, -1.0])
    obs_edge, *_, info_edge = edge.step(far)
    obs_inside, *_, info_inside = inside.step(0.8 * far)
    np.testing.assert_array_equal(obs_edge, obs_inside)
    np.testing.assert_array_equal(info_edge["joint_pos"], info_inside["joint_pos"])
    edge.close()
    inside.close()


def test_grasp_gives_the_room_to_the_shoulder_and_keeps_the_hand_a_sign() -> None:
    env = GraspEnv(reward_mode="sparse", action_room=0.5)
    env.reset(seed=0)
    env.step(np.array([0.5, -1.0]))
    assert env.data.ctrl[0] == pytest.approx(0.75 * SHOULDER_LIMIT)
    np.testing.assert_allclose(env.action_scale_deg, [150, 160])
    env.close()


def test_dot_places_the_agent_at_the_scaled_and_clipped_action() -> None:
    env = DotEnv(action_room=0.5)
    env.reset(seed=0)
    env.step(np.array([0.5, -0.9]))
    np.testing.assert_array_equal(env._agent, [0.75, -1.0])
    np.testing.assert_allclose(env.action_scale_deg, [135, 135])


@pytest.mark.parametrize("room", [-0.1, 1.5])
def test_a_room_outside_zero_to_one_is_refused_by_the_config_and_the_envs(room: float) -> None:
    with pytest.raises(ValidationError, match="action_room"):
        EnvConfig(action_room=room)
    for build in (ReachEnv, GraspEnv, DotEnv):
        with pytest.raises(ValueError, match=r"action_room must be in \[0, 1\]"):
            build(action_room=room)


def test_make_env_builds_the_env_with_the_config_s_room() -> None:
    env = make_env(EnvConfig(name="reach", image_size=(16, 16), action_room=0.25))
    np.testing.assert_allclose(env.unwrapped.action_scale_deg, [112.5, 112.5, 112.5])
    env.close()
