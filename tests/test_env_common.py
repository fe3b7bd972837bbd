"""Properties shared by the MuJoCo envs: gymnasium API, seeding, held-out targets, headless GL."""

from __future__ import annotations

import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from icac.sim_workers.grasp import GraspEnv
from icac.sim_workers.reach import ReachEnv
from icac.sim_workers.registration import ENV_IDS

ENVS = {"reach": ReachEnv, "grasp": GraspEnv}


@pytest.fixture(scope="module", params=sorted(ENVS))
def env(request: pytest.FixtureRequest) -> gym.Env:
    made = ENVS[request.param]()
    yield made
    made.close()


def test_gymnasium_env_checker_passes(env: gym.Env) -> None:
    check_env(env, skip_render_check=True)


@pytest.mark.parametrize("name", sorted(ENVS))
def test_registered_under_icac_namespace_with_options(name: str) -> None:
    env = gym.make(ENV_IDS[name], reward_mode="sparse", image_size=(24, 40))
    obs, _ = env.reset(seed=0)
    assert ENV_IDS[name].startswith("icac/")
    assert obs.shape == (24, 40, 3) and obs.dtype == np.uint8
    assert env.unwrapped.reward_mode == "sparse"
    env.close()


def test_default_image_sizes_and_action_scales() -> None:
    reach, grasp = ReachEnv(), GraspEnv()
    assert reach.observation_space.shape == (84, 84, 3)
    assert grasp.observation_space.shape == (32, 64, 3)
    assert reach.action_space.shape == (3,) and grasp.action_space.shape == (2,)
    np.testing.assert_allclose(reach.action_scale_deg, [90, 90, 90])
    np.testing.assert_allclose(grasp.action_scale_deg, [100, 160])
    reach.close()
    grasp.close()


def test_same_seed_and_actions_give_same_images_and_rewards(env: gym.Env) -> None:
    actions = np.random.default_rng(7).uniform(-1, 1, (6, *env.action_space.shape))

    def rollout() -> tuple[list[np.ndarray], list[float]]:
        obs, _ = env.reset(seed=123)
        images, rewards = [obs], []
        for a in actions:
            obs, reward, terminated, truncated, _ = env.step(a)
            images.append(obs)
            rewards.append(reward)
            if terminated or truncated:
                break
        return images, rewards

    first, second = rollout(), rollout()
    assert first[1] == second[1]
    for a, b in zip(first[0], second[0], strict=True):
        np.testing.assert_array_equal(a, b)


def test_different_seeds_place_different_targets(env: gym.Env) -> None:
    a, _ = env.reset(seed=1)
    b, _ = env.reset(seed=2)
    assert not np.array_equal(a, b)


def test_held_out_targets_are_fixed_ordered_and_never_trained_on(env: gym.Env) -> None:
    held = env.unwrapped.eval_targets
    assert len(held) == env.unwrapped.num_eval_targets == 20
    other = type(env.unwrapped)(num_eval_targets=5)
    np.testing.assert_array_equal(other.eval_targets.positions, held.positions[:5])
    other.close()
    for i in (0, 7, 19):
        _, info = env.reset(options={"eval_target": i})
        np.testing.assert_allclose(info["target"], held.positions[i], atol=1e-9)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    draw = env.unwrapped.sample_target
    trained = [held.sample_training(draw, rng) for _ in range(300)]
    gaps = [np.min(np.linalg.norm(held.positions - xy, axis=1)) for xy in trained]
    assert min(gaps) >= held.margin


@pytest.mark.parametrize("bad", [-1, 20, 2.0, "3"])
def test_invalid_eval_target_is_rejected(env: gym.Env, bad: object) -> None:
    with pytest.raises(ValueError, match="eval_target"):
        env.reset(options={"eval_target": bad})


def test_rgb_array_render_is_a_larger_view() -> None:
    env = ReachEnv(render_mode="rgb_array", render_size=(120, 160))
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert ReachEnv().render() is None


def _python(code: str, **env: str) -> subprocess.CompletedProcess[str]:
    child_env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"} | env
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=child_env, timeout=60
    )


def test_mujoco_gl_defaults_to_egl_before_mujoco_is_imported() -> None:
    done = _python(
        "import os, sys; import icac.sim_workers.gl; "
        "print(os.environ['MUJOCO_GL'], 'mujoco' in sys.modules)"
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["egl", "True"]


@pytest.mark.parametrize(
    ("variables", "code"),
    [
        ({"MUJOCO_GL": "no-such-backend"}, "import icac.sim_workers.gl"),
        (
            {"MUJOCO_GL": "egl", "MUJOCO_EGL_DEVICE_ID": "999"},
            "from icac.sim_workers.gl import make_renderer, mujoco; "
            "make_renderer(mujoco.MjModel.from_xml_string('<mujoco/>'), 8, 8)",
        ),
    ],
)
def test_missing_gl_backend_raises_a_clear_error(variables: dict[str, str], code: str) -> None:
    done = _python(code, **variables)
    assert done.returncode != 0
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("RuntimeError:")
    assert "MUJOCO_GL" in last and "libegl1" in last and "libosmesa6" in last
