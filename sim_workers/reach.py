"""Vision-based learning-to-reach (paper Sec. 3.2.1) as a MuJoCo gymnasium env.

A 3-DoF yaw–pitch–pitch arm with a gripper (assets/reach.xml) and a red cylinder target on the
table, seen by a camera vertically above. An action a ∈ [-1, 1]^3 sets the joint position
targets q = a·π/2 (each joint in [-π/2, π/2]; with ``action_room`` r > 0,
q = clip((1 + r)·a, -1, 1)·π/2, so the limits lie inside the box); the servos then run for a
fixed 0.3 s of simulated time, after which the arm has settled. The elbow bends one way only,
so each target in the workspace has one arm configuration that reaches it exactly (near the
sides a folded pose also hits the success disc: docs/environments.md). The reward is Sec.
3.2.1's: +10 when the gripper centre is within the success radius of the target centre (ends
the episode), else -distance (dense) or 0 (sparse); at most 10 steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any, Literal

import numpy as np

from icac.sim_workers.env_args import action_gain, command_fraction
from icac.sim_workers.gl import mujoco
from icac.sim_workers.table_env import TableTaskEnv

ASSET = Path(__file__).parent / "assets" / "reach.xml"
MAX_STEPS = 10
PHYSICS_STEPS = 60  # 60 × 5 ms = 0.3 s per env step: the servos settle within it
TARGET_AREA_FRACTION = 0.09  # the success disc is 9 % of the reachable area (Sec. 3.2.1)
SUCCESS_REWARD = 10.0
EVAL_MARGIN = 0.01  # training targets keep 1 cm from every held-out target
JOINT_LIMIT = math.pi / 2
ELBOW_ZERO = math.pi / 2  # at q3 = 0 the forearm hangs 90° down from the horizontal upper arm


@dataclass(frozen=True)
class Arm:
    """The chain's lengths (m): shoulder height above the target centre, upper arm, forearm."""

    drop: float
    upper: float
    fore: float

    def plane_ik(self, rho: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q2, q3, ok) putting the gripper centre at distance ``rho`` from the yaw axis and at
        the target centre's height; ok where the joints are within [-π/2, π/2]. The elbow's
        bend q3 + π/2 lies in [0, π], so the solution is unique (no elbow-down twin)."""
        z = -self.drop
        cos_bend = (rho**2 + z**2 - self.upper**2 - self.fore**2) / (2 * self.upper * self.fore)
        bend = np.arccos(np.clip(cos_bend, -1.0, 1.0))
        offset = np.arctan2(self.fore * np.sin(bend), self.upper + self.fore * np.cos(bend))
        q2 = np.arctan2(z, rho) + offset
        q3 = bend - ELBOW_ZERO
        ok = (np.abs(cos_bend) <= 1.0) & (np.abs(q2) <= JOINT_LIMIT)
        return q2, q3, ok

    def aim(self, xy: np.ndarray) -> tuple[np.ndarray, bool]:
        """Joint angles aiming the gripper centre at ``xy`` (relative to the base), and whether
        they reach it within the joint limits (beyond full stretch the arm stretches toward it)."""
        q1 = math.atan2(xy[1], xy[0])
        q2, q3, ok = self.plane_ik(np.asarray(math.hypot(xy[0], xy[1])))
        return np.array([q1, float(q2), float(q3)]), bool(ok) and abs(q1) <= JOINT_LIMIT

    def inverse_kinematics(self, xy: np.ndarray) -> np.ndarray | None:
        """Joint angles reaching the target centre at ``xy`` (relative to the base), or None."""
        q, ok = self.aim(xy)
        return q if ok else None


@dataclass(frozen=True)
class Workspace:
    """Where targets can stand, in polar cells (radius, angle) around joint 1's axis."""

    cells: np.ndarray  # (n_radius, n_angle) bool: reachable
    radius_step: float
    angle_step: float
    base_xy: np.ndarray

    @property
    def area(self) -> float:
        """Reachable area on the table plane (m²): Σ r·Δr·Δθ over reachable cells."""
        radii = (np.arange(self.cells.shape[0]) + 0.5) * self.radius_step
        return float(np.sum(radii * self.cells.sum(axis=1)) * self.radius_step * self.angle_step)

    @property
    def max_radius(self) -> float:
        return self.cells.shape[0] * self.radius_step

    def contains(self, xy: np.ndarray) -> bool:
        rel = np.asarray(xy, dtype=np.float64) - self.base_xy
        r_idx = int(math.hypot(rel[0], rel[1]) / self.radius_step)
        if r_idx >= self.cells.shape[0]:
            return False
        a_idx = int((math.atan2(rel[1], rel[0]) + math.pi) / self.angle_step) % self.cells.shape[1]
        return bool(self.cells[r_idx, a_idx])

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """A point drawn uniformly from the reachable area (rejection from the bounding square)."""
        while True:
            xy = self.base_xy + rng.uniform(-self.max_radius, self.max_radius, size=2)
            if self.contains(xy):
                return xy


def target_mask(rgb: Any) -> Any:
    """The target's red pixels (its geom is RGB 0.9 0.05 0.05) in RGB images on the 0–255
    scale, [..., H, W, 3] → [..., H, W] bool; numpy arrays or torch tensors alike."""
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return (r > 150) & (g < 80) & (b < 80)


@cache
def arm_workspace(
    arm: Arm,
    clearance: float,
    base_xy: tuple[float, float] = (0.0, 0.0),
    radius_step: float = 1e-3,
    angle_step: float = math.radians(0.25),
) -> Workspace:
    """Table points in front of the base (joint 1 in [-π/2, π/2]) whose centre the gripper
    reaches at the target's height, at least ``clearance`` from the yaw axis (a target there
    stands clear of the base column). A cell counts if the inverse kinematics of its centre
    radius has a solution within the joint box."""
    n_radius = math.ceil((arm.upper + arm.fore) / radius_step) + 1
    radii = (np.arange(n_radius) + 0.5) * radius_step
    reachable = arm.plane_ik(radii)[2] & (radii >= clearance)
    angles = (np.arange(round(2 * math.pi / angle_step)) + 0.5) * angle_step - math.pi
    in_front = np.abs(angles) <= JOINT_LIMIT
    return Workspace(np.outer(reachable, in_front), radius_step, angle_step, np.asarray(base_xy))


def success_radius(area: float, fraction: float = TARGET_AREA_FRACTION) -> float:
    """Radius of the disc whose area is ``fraction`` of ``area``: r = sqrt(f·A/π)."""
    return math.sqrt(fraction * area / math.pi)


class ReachEnv(TableTaskEnv):
    """3-DoF arm reaching a red cylinder from an 84×84 top-down RGB image (Sec. 3.2.1).

    ``arm.inverse_kinematics(xy - base)`` gives the joint angles that reach a target at ``xy``."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}  # noqa: RUF012 (gymnasium API)

    def __init__(
        self,
        reward_mode: Literal["dense", "sparse"] = "dense",
        image_size: tuple[int, int] = (84, 84),
        render_mode: str | None = None,
        render_size: tuple[int, int] = (480, 480),
        num_eval_targets: int = 20,
        action_room: float = 0.0,
    ) -> None:
        self._load(ASSET, reward_mode, render_mode)
        self._gain = action_gain(action_room)
        self._gripper = self.model.site("gripper_centre").id
        self._base_xy = self.model.body("link1").pos[:2].copy()
        target_height = float(self.model.body("target").pos[2])
        self.arm = Arm(
            drop=float(self.model.body("link1").pos[2]) - target_height,
            upper=float(self.model.body("link3").pos[0]),
            fore=float(self.model.site("gripper_centre").pos[0]),
        )
        clearance = float(self.model.geom("base").size[0] + self.model.geom("target").size[0])
        self.workspace = arm_workspace(self.arm, clearance, tuple(self._base_xy))
        self.reachable_area = self.workspace.area
        self.success_radius = success_radius(self.reachable_area)
        self.sample_target = self.workspace.sample  # the training distribution of targets
        self._finish(
            sample_target=self.sample_target,
            eval_margin=EVAL_MARGIN,
            num_eval_targets=num_eval_targets,
            action_scale_deg=np.full(3, self._gain * math.degrees(JOINT_LIMIT)),
            camera="top",
            image_size=image_size,
            render_size=render_size,
        )
        self._steps = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        target = self.eval_targets.for_reset(options, self.sample_target, self.np_random)
        mujoco.mj_resetData(self.model, self.data)
        self.data.mocap_pos[0, :2] = target
        mujoco.mj_forward(self.model, self.data)
        self._steps = 0
        return self.camera.render(self.data), self._info(self._distance(), success=False)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self.data.ctrl[:] = command_fraction(action, self._gain) * JOINT_LIMIT  # q = a·π/2
        mujoco.mj_step(self.model, self.data, nstep=PHYSICS_STEPS)
        self._steps += 1
        distance = self._distance()
        success = distance < self.success_radius
        reward = self._reward(distance, success)
        truncated = self._steps >= MAX_STEPS and not success
        obs = self.camera.render(self.data)
        return obs, reward, success, truncated, self._info(distance, success)

    def _reward(self, distance: float, success: bool) -> float:
        """Sec. 3.2.1: +10 on success, else -‖c_t - c_g‖ (dense) or 0 (sparse)."""
        if success:
            return SUCCESS_REWARD
        return -distance if self.reward_mode == "dense" else 0.0

    def _distance(self) -> float:
        """Distance from the gripper centre to the target's centre (m)."""
        gap = self.data.site_xpos[self._gripper] - self.data.mocap_pos[0]
        return float(np.linalg.norm(gap))

    def _info(self, distance: float, success: bool) -> dict[str, Any]:
        return {
            "success": success,
            "distance": distance,
            "target": self.data.mocap_pos[0, :2].copy(),
            "joint_pos": self.data.qpos.copy(),
        }
