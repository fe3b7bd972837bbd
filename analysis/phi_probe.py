"""What does a run's φ know? Linear probes from φ to the target and gripper positions (reach).

Computes φ of rendered reach frames (random targets, random arm poses) with the encoder of a run's
checkpoint and with a freshly initialised encoder of the same config, fits ridge regressions
φ → target (x, y) and φ → gripper (x, y) on 75 % of the frames and prints R² on the rest, with
the number of φ units that are not dead and the median distance between two frames' φ (the
scale the ITM's e_max acts on). A φ that cannot locate the target cannot drive a reaching policy.

    .venv/bin/python analysis/phi_probe.py RUN_DIR [--frames 800]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from phi_stats import active_units, probe_frames, probe_r2

from icac.agent.cacla import CaclaLearner
from icac.services.checkpoint import load_checkpoint
from icac.services.config import ConfigError, env_spec, load_run_config


def median_distance(phi: np.ndarray) -> float:
    """Median Euclidean distance between the φ of two frames (the ITM's e_max is on this scale)."""
    gaps = phi[:, None, :] - phi[None, :, :]
    upper = np.triu_indices(len(phi), k=1)
    return float(np.median(np.linalg.norm(gaps, axis=-1)[upper]))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="phi_probe", description=__doc__.split("\n\n")[0])
    p.add_argument("run_dir", type=Path)
    p.add_argument("--frames", type=int, default=800)
    p.add_argument("--seed", type=int, default=12345)
    args = p.parse_args(argv)
    try:
        cfg = load_run_config(args.run_dir)
        state = load_checkpoint(args.run_dir / "checkpoints")
    except (ConfigError, RuntimeError) as err:
        print(f"phi_probe: {err}", file=sys.stderr)
        return 2
    if state is None or cfg.agent.algo == "ddpg" or cfg.env.name != "reach":
        print("phi_probe: needs a reach icac/cacla run with a checkpoint", file=sys.stderr)
        return 2
    obs_shape, action_dim = cfg.obs_shape, env_spec(cfg.env.name).action_dim
    fresh = CaclaLearner(cfg.agent, obs_shape, action_dim)
    trained = CaclaLearner(cfg.agent, obs_shape, action_dim)
    trained.load_state_dict(state["core"]["algo"])
    obs, targets, grippers = probe_frames(cfg.env, args.frames, args.seed)
    print(f"{args.run_dir}: {state['core']['updates']} updates, {len(obs)} frames")
    print(
        f"{'encoder':<22}{'R² target xy':>14}{'R² gripper xy':>15}{'active φ units':>16}"
        f"{'median ‖φi − φj‖':>18}"
    )
    for name, learner in (("fresh (init)", fresh), ("trained (checkpoint)", trained)):
        phi = learner.phi(obs)
        print(
            f"{name:<22}{probe_r2(phi, targets):>14.3f}{probe_r2(phi, grippers):>15.3f}"
            f"{active_units(phi):>16d}{median_distance(phi):>18.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
