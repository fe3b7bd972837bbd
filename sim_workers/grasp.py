"""Vision-based learning-to-grasp with a NICO-like robot (paper Sec. 3.2.2) as a MuJoCo env.

NICO, seated at a table (assets/grasp.xml), controls 2 DoF: the right shoulder r_shoulder_z
and the hand (open/close). An action a ∈ [-1, 1]^2 sets the shoulder target a0·100° (servo,
torque- and so speed-limited by the physics); a1 > 0 then closes the hand, a1 ≤ 0 leaves it
open. Each close runs the paper's grasp check: the shoulder moves 20° opposite to the shoulder
change just applied and the object must stay within 0.04 m of the hand centre, gripped by the
fingers (touching both the index fingers and the thumb). A pass ends the episode with +10;
otherwise the hand opens and the shoulder returns to its target. A toppled object gives -10 and
ends the episode; else the reward is -‖c_t - c_h‖ (dense) or 0 (sparse). At most 20 steps.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Literal

import numpy as np

from icac.sim_workers.env_args import action_gain, command_fraction
from icac.sim_workers.gl import mujoco
from icac.sim_workers.table_env import TableTaskEnv

ASSET = Path(__file__).parent / "assets" / "grasp.xml"
MAX_STEPS = 20
SHOULDER_LIMIT = math.radians(100.0)  # paper: shoulder in [-100°, 100°]
HAND_SCALE_DEG = 160.0  # paper: NICO's hand joints span [-160°, 160°]; a1 > 0 means closed
HOME = math.radians(-40.0)  # shoulder at reset: the hand rests right of every object position
OBJECT_RANGE = (math.radians(-15.0), math.radians(65.0))  # shoulder angles of graspable spots
CHECK_ANGLE = math.radians(20.0)  # Sec. 3.2.2: move the shoulder 20° back to test a grasp
GRASP_THRESHOLD = 0.04  # m, Sec. 3.2.2
TOPPLE_COS = 0.5  # toppled once the object's axis leans more than 60° from vertical
SUCCESS_REWARD, TOPPLE_REWARD = 10.0, -10.0
EVAL_MARGIN = 0.01  # training objects keep 1 cm from every held-out position
MOVE_STEPS = 125  # physics steps of 4 ms for a shoulder move (0.5 s: a full sweep settles)
HAND_STEPS = 50  # 0.2 s to close or open the hand
CHECK_STEPS = 75  # 0.3 s for the 20° check move and for the return


class GraspEnv(TableTaskEnv):
    """NICO grasping a cylinder on a table from a 32×64 RGB image (Sec. 3.2.2)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}  # noqa: RUF012 (gymnasium API)

    def __init__(
        self,
        reward_mode: Literal["dense", "sparse"] = "dense",
        image_size: tuple[int, int] = (32, 64),
        render_mode: str | None = None,
        render_size: tuple[int, int] = (480, 480),
        num_eval_targets: int = 20,
        action_room: float = 0.0,
    ) -> None:
        self._load(ASSET, reward_mode, render_mode)
        self._gain = action_gain(action_room)  # on the shoulder; the hand's action is a sign
        m = self.model
        self._shoulder_qpos = m.joint("r_shoulder_z").qposadr[0]
        self._object = m.body("object").id
        self._object_qpos = m.joint("object").qposadr[0]
        self._object_geom = m.geom("object").id
        self._hand_centre = m.site("hand_centre").id
        self._index_geoms = self._subtree_geoms("index_1") | self._subtree_geoms("index_2")
        self._thumb_geoms = self._subtree_geoms("thumb")
        self._hand_closed = np.array([m.actuator_ctrlrange[i, 0] for i in (1, 2)])
        centre, self._shoulder_axis = self._hand_centre_at(0.0)
        self._arm_offset = centre[:2] - self._shoulder_axis  # axis → hand centre at shoulder 0
        self._object_z = self._table_top() + m.geom("object").size[1]
        self._finish(
            sample_target=self.sample_target,
            eval_margin=EVAL_MARGIN,
            num_eval_targets=num_eval_targets,
            action_scale_deg=np.array([self._gain * math.degrees(SHOULDER_LIMIT), HAND_SCALE_DEG]),
            camera="table_view",
            image_size=image_size,
            render_size=render_size,
        )
        self._shoulder_target = HOME
        self._steps = 0

    # --- scene geometry -------------------------------------------------------------------
    def _subtree_geoms(self, body: str) -> set[int]:
        root = self.model.body(body).id
        bodies = {root}
        for b in range(root + 1, self.model.nbody):
            if self.model.body_parentid[b] in bodies:
                bodies.add(b)
        return {g for g in range(self.model.ngeom) if self.model.geom_bodyid[g] in bodies}

    def _hand_centre_at(self, shoulder: float) -> tuple[np.ndarray, np.ndarray]:
        """Hand centre position for a shoulder angle (kinematics only), and the shoulder axis."""
        self.data.qpos[self._shoulder_qpos] = shoulder
        mujoco.mj_kinematics(self.model, self.data)
        axis = self.data.xanchor[self.model.joint("r_shoulder_z").id]
        return self.data.site_xpos[self._hand_centre].copy(), axis[:2].copy()

    def _table_top(self) -> float:
        table = self.model.geom("table")
        return float(table.pos[2] + table.size[2])

    def sample_target(self, rng: np.random.Generator) -> np.ndarray:
        """A graspable spot: the hand centre's position for a shoulder angle in OBJECT_RANGE."""
        angle = rng.uniform(*OBJECT_RANGE)
        c, s = math.cos(angle), math.sin(angle)
        rotation = np.array([[c, -s], [s, c]])
        return self._shoulder_axis + rotation @ self._arm_offset

    def grasp_angle(self) -> float:
        """Shoulder angle (rad) that brings the hand centre to the object (for scripted tests)."""
        rel = self.data.xpos[self._object, :2] - self._shoulder_axis
        angle = math.atan2(rel[1], rel[0]) - math.atan2(self._arm_offset[1], self._arm_offset[0])
        return math.remainder(angle, 2 * math.pi)

    # --- gymnasium API --------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        spot = self.eval_targets.for_reset(options, self.sample_target, self.np_random)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._shoulder_qpos] = HOME
        self.data.qpos[self._object_qpos : self._object_qpos + 7] = [
            *spot,
            self._object_z,
            1,
            0,
            0,
            0,
        ]
        self._shoulder_target = HOME
        self._command(HOME, closed=False)
        mujoco.mj_forward(self.model, self.data)
        self._steps = 0
        return self.camera.render(self.data), self._info(success=False, toppled=False)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        action = np.asarray(action, dtype=np.float64)
        target = float(command_fraction(action[0], self._gain)) * SHOULDER_LIMIT
        change = target - self._shoulder_target
        self._shoulder_target = target
        self._run(target, closed=False, steps=MOVE_STEPS)
        success = bool(action[1] > 0) and self._grasp_check(target, change)
        toppled = self._toppled()
        self._steps += 1
        reward = self._reward(success, toppled)
        terminated = success or toppled
        truncated = self._steps >= MAX_STEPS and not terminated
        obs = self.camera.render(self.data)
        return obs, reward, terminated, truncated, self._info(success, toppled)

    # --- task logic -----------------------------------------------------------------------
    def _grasp_check(self, target: float, change: float) -> bool:
        """Sec. 3.2.2: close, move the shoulder 20° against the last change, test the grip."""
        self._run(target, closed=True, steps=HAND_STEPS)
        back = -math.copysign(CHECK_ANGLE, change) if change != 0 else -CHECK_ANGLE
        check = float(np.clip(target + back, -SHOULDER_LIMIT, SHOULDER_LIMIT))
        self._run(check, closed=True, steps=CHECK_STEPS)
        if self._distance() < GRASP_THRESHOLD and self.gripped():
            return True
        self._run(check, closed=False, steps=HAND_STEPS)  # open the hand, then return
        self._run(target, closed=False, steps=CHECK_STEPS)
        return False

    def _reward(self, success: bool, toppled: bool) -> float:
        """Sec. 3.2.2: +10 success, -10 toppled, else -‖c_t - c_h‖ (dense) or 0 (sparse)."""
        if toppled:
            return TOPPLE_REWARD
        if success:
            return SUCCESS_REWARD
        return -self._distance() if self.reward_mode == "dense" else 0.0

    def _command(self, shoulder: float, closed: bool) -> None:
        self.data.ctrl[0] = shoulder
        self.data.ctrl[1:3] = self._hand_closed if closed else 0.0

    def _run(self, shoulder: float, closed: bool, steps: int) -> None:
        self._command(shoulder, closed)
        mujoco.mj_step(self.model, self.data, nstep=steps)

    def _distance(self) -> float:
        """‖c_t - c_h‖: object centre to hand centre (m)."""
        gap = self.data.xpos[self._object] - self.data.site_xpos[self._hand_centre]
        return float(np.linalg.norm(gap))

    def gripped(self) -> bool:
        """The object touches an index finger and the thumb (held by contact and friction)."""
        touching: set[int] = set()
        for contact in self.data.contact[: self.data.ncon]:
            pair = (int(contact.geom1), int(contact.geom2))
            if self._object_geom in pair:
                touching.add(pair[0] if pair[1] == self._object_geom else pair[1])
        return bool(touching & self._index_geoms) and bool(touching & self._thumb_geoms)

    def _toppled(self) -> bool:
        """Knocked over (axis more than 60° from vertical) or off the table."""
        up_z = self.data.xmat[self._object].reshape(3, 3)[2, 2]
        return bool(up_z < TOPPLE_COS or self.data.xpos[self._object, 2] < self._table_top())

    def _info(self, success: bool, toppled: bool) -> dict[str, Any]:
        return {
            "success": success,
            "toppled": toppled,
            "distance": self._distance(),
            "shoulder_deg": math.degrees(float(self.data.qpos[self._shoulder_qpos])),
            "target": self.data.xpos[self._object, :2].copy(),
            "object": self.data.xpos[self._object].copy(),
            "gripped": self.gripped(),
        }
