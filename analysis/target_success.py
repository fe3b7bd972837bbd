"""Which held-out targets a sparse-reach run's test trials hit: the success rate per target over
the trials from episode --from to --to, with each target's place seen from the arm's base.

A test trial's line holds the return per target ("returns", in the held-out order). Sparse reach
pays +10 on success and 0 otherwise (Sec. 3.2.1), so a target was hit when its return is > 0;
dense returns do not say it, and dense runs are refused. Prints a markdown table: one row per
target (x, y, distance and angle from the base), one column per run and their mean; then each
run's success on the targets to the left (more than --side-deg left of straight ahead), in
front and to the right: a run that never learned one side of the workspace shows there.

    .venv/bin/python analysis/target_success.py --from 2000 --to 4000 RUN_DIR...
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from icac.services.config import ConfigError, RunConfig, load_run_config
from icac.services.list_file_parser import RUN_DIRS_HELP, ListFileParser
from icac.services.metrics import read_metrics
from icac.services.plot import metrics_file
from icac.sim_workers.make import make_env


def target_hits(run_dir: Path, cfg: RunConfig, start: int, stop: int) -> np.ndarray:
    """[trials, targets] bool: which targets each test trial in [start, stop] episodes hit."""
    if (cfg.env.name, cfg.env.reward) != ("reach", "sparse"):
        raise ConfigError(
            f"{run_dir} is {cfg.env.name} {cfg.env.reward}: only sparse reach returns say "
            "whether a target was hit"
        )
    path = metrics_file(run_dir)
    trials = {}
    for rec in read_metrics(path):
        if rec.get("kind") == "eval" and start <= rec.get("episodes", -1) <= stop:
            if not isinstance(rec.get("returns"), list):
                raise ConfigError(
                    f"{path}: the test trial at {rec['episodes']} episodes has no per-target "
                    "returns (runs from before 17 December 2026 in process did not log them)"
                )
            trials[rec["episodes"]] = rec["returns"]
    if not trials:
        raise ConfigError(f"{path} has no test trial from {start} to {stop} episodes")
    if len({len(r) for r in trials.values()}) != 1:
        raise ConfigError(f"{path}: the test trials cover different numbers of targets")
    return np.array([trials[k] for k in sorted(trials)], dtype=np.float64) > 0.0


def bearing_deg(positions: np.ndarray, base: np.ndarray) -> np.ndarray:
    """Each target's direction from `base` in degrees: 0° straight ahead, positive to the left."""
    rel = positions - base
    return np.degrees(np.arctan2(rel[:, 1], rel[:, 0]))


def target_table(runs: dict[str, np.ndarray], positions: np.ndarray, base: np.ndarray) -> str:
    """Markdown: per target its place from `base` and each run's success rate, then the mean."""
    head = ["target", "x, y (cm)", "distance (cm)", "angle (°)", *runs, "mean"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    rates = np.array([hits.mean(0) for hits in runs.values()])  # [runs, targets]
    angles = bearing_deg(positions, base)
    for i, rate in enumerate(rates.T):
        dx, dy = (positions[i] - base) * 100.0
        cells = [str(i), f"{dx:.1f}, {dy:.1f}", f"{np.hypot(dx, dy):.1f}"]
        cells += [f"{angles[i]:.0f}", *(f"{r:.2f}" for r in rate)]
        lines.append("| " + " | ".join([*cells, f"{rate.mean():.2f}"]) + " |")
    return "\n".join(lines)


def side_table(
    runs: dict[str, np.ndarray], positions: np.ndarray, base: np.ndarray, side_deg: float
) -> str:
    """Markdown: per run the success rate on the targets left of +side_deg, between, and right
    of −side_deg (`bearing_deg`)."""
    angle = bearing_deg(positions, base)
    sides = {
        "left": angle > side_deg,
        "front": np.abs(angle) <= side_deg,
        "right": angle < -side_deg,
    }
    head = ["run", *(f"{name} (n = {int(mask.sum())})" for name, mask in sides.items())]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label, hits in runs.items():
        cells = [f"{hits[:, m].mean():.2f}" if m.any() else "—" for m in sides.values()]
        lines.append("| " + " | ".join([label, *cells]) + " |")
    return "\n".join(lines)


def labelled(dirs: list[Path]) -> list[tuple[str, Path]]:
    """Each run dir's name, or parent/name for all when two names are the same."""
    names = [d.name for d in dirs]
    if len(set(names)) < len(names):
        names = [f"{d.parent.name}/{d.name}" for d in dirs]
    if len(set(names)) < len(names):
        raise ConfigError("a run directory is named twice")
    return list(zip(names, dirs, strict=True))


def parser() -> argparse.ArgumentParser:
    p = ListFileParser(prog="target_success", description=__doc__.split("\n\n")[0])
    p.add_argument(
        "runs",
        nargs="+",
        type=Path,
        metavar="RUN_DIR",
        help=RUN_DIRS_HELP,
    )
    p.add_argument("--from", dest="start", type=int, default=0, help="first trial's episodes")
    p.add_argument("--to", dest="stop", type=int, default=10**9, help="last trial's episodes")
    p.add_argument(
        "--side-deg",
        type=float,
        default=40.0,
        help="targets more than this many degrees off straight ahead count as left or right",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        configs = {label: (d, load_run_config(d)) for label, d in labelled(args.runs)}
        envs = [cfg.env for _, cfg in configs.values()]
        if any(e != envs[0] for e in envs):
            raise ConfigError("the runs are on different envs: compare runs of one env config")
        runs = {k: target_hits(d, cfg, args.start, args.stop) for k, (d, cfg) in configs.items()}
        if len({h.shape[1] for h in runs.values()}) != 1:
            raise ConfigError("the runs' test trials cover different numbers of targets")
    except ConfigError as err:
        print(f"target_success: {err}", file=sys.stderr)
        return 2
    env = make_env(envs[0]).unwrapped
    try:
        count = next(iter(runs.values())).shape[1]
        positions, base = env.eval_targets.positions[:count], env.workspace.base_xy
    finally:
        env.close()
    print(target_table(runs, positions, base))
    print(f"\nby direction (left and right: more than {args.side_deg:g}° off straight ahead)\n")
    print(side_table(runs, positions, base, args.side_deg))
    print("\ntest trials per run: " + ", ".join(f"{k} {len(h)}" for k, h in runs.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
