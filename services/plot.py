"""``icac-plot``: learning curves like the paper's Fig. 5 and the statistics of its Table 2.

Each RUN_DIR holds config.json and metrics.jsonl (or metrics.jsonl.gz, as archived in
docs/results/runs/). Runs are grouped by setting (env, reward), one
panel each like Fig. 5 (a) and (b), and within a panel by algorithm: one line per algorithm, the
mean over its seeds of the test-trial mean return (``eval`` lines) against training episodes, with
a band of ± one standard deviation over the seeds that reached that point (population std).

Table 2 (Sec. 3.2.1): learning speed = the mean extrinsic return per training episode over the
whole run; final performance = the same over the last 100 training episodes (``episode`` lines);
each printed as mean ± std over seeds, with a third row: the mean test-trial return from training
episode ``--tests-from`` on; ``--stays-above T`` adds a row: the test from which each algorithm's
mean curve stays at T or more to its end. ``--episodes N`` cuts every run to its first N training
episodes (and the test trials taken by then), so that runs of different lengths compare on equal
terms.
``--per-run`` adds a line per run: its tests from ``--tests-from`` on, its training success from
that episode on, its mean policy lag (the learner's updates when an episode was stored minus the
version of the policy that acted it) and its wall-clock.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from icac.services.config import ConfigError, load_run_config
from icac.services.list_file_parser import RUN_DIRS_HELP, ListFileParser
from icac.services.metrics import read_metrics

ALGOS = {  # in the paper's column order: label, colour
    "ddpg": ("DDPG", "tab:green"),
    "cacla": ("Deep CACLA", "tab:orange"),
    "icac": ("Deep ICAC", "tab:blue"),
}
FINAL_EPISODES = 100  # Table 2: final performance = the last 100 training episodes
PANEL_INCHES = (6.0, 4.5)
METRICS_FILES = ("metrics.jsonl", "metrics.jsonl.gz")  # a live run's, an archived run's


@dataclass(frozen=True)
class Run:
    """One run directory's curves."""

    path: Path
    setting: tuple[str, str]  # (env, reward)
    algo: str
    seed: int
    eval_episodes: np.ndarray  # training episodes stored before each test trial
    eval_returns: np.ndarray  # its mean extrinsic return over the held-out targets
    train_returns: np.ndarray  # extrinsic return of each training episode, in order
    train_success: np.ndarray  # 1.0 / 0.0 per training episode; NaN where a line lacks it
    train_lag: np.ndarray  # updates − policy_version per training episode; NaN where unlogged
    train_times: np.ndarray  # wall time each training episode was logged; NaN where unlogged


def metrics_file(run_dir: Path) -> Path:
    """RUN_DIR's metrics.jsonl, or its archived metrics.jsonl.gz; ConfigError if neither."""
    found = next((m for m in map(Path(run_dir).joinpath, METRICS_FILES) if m.exists()), None)
    if found is None:
        raise ConfigError(f"{run_dir} has no {' or '.join(METRICS_FILES)}")
    return found


def load_run(path: Path) -> Run:
    """Read RUN_DIR/config.json and RUN_DIR/metrics.jsonl; raises ConfigError with the reason."""
    path = Path(path)
    cfg = load_run_config(path)
    metrics = metrics_file(path)
    evals: dict[int, float] = {}
    train: dict[int, tuple[float, float, float, float]] = {}
    for rec in read_metrics(metrics):  # keyed by episode count: a repeated line counts once
        try:
            if rec.get("kind") == "eval":
                evals[int(rec["episodes"])] = float(rec["mean_return"])
            elif rec.get("kind") == "episode":
                train[int(rec["episodes"])] = _episode_columns(rec)
        except (KeyError, TypeError, ValueError) as err:
            raise ConfigError(f"{metrics}: malformed {rec.get('kind')} line: {err!r}") from err
    xs = sorted(evals)
    columns = np.array([train[k] for k in sorted(train)], dtype=np.float64).reshape(-1, 4)
    return Run(
        path=path,
        setting=(cfg.env.name, cfg.env.reward),
        algo=cfg.agent.algo,
        seed=cfg.agent.seed,
        eval_episodes=np.array(xs, dtype=np.int64),
        eval_returns=np.array([evals[x] for x in xs], dtype=np.float64),
        train_returns=columns[:, 0],
        train_success=columns[:, 1],
        train_lag=columns[:, 2],
        train_times=columns[:, 3],
    )


def _episode_columns(rec: dict) -> tuple[float, float, float, float]:
    """An ``episode`` line's return, success, policy lag and time (NaN for what it lacks)."""
    nan = float("nan")
    if "policy_lag" in rec:  # an in-process run acted with a lagged policy (agent/loop.py)
        lag = float(rec["policy_lag"])
    elif "updates" in rec and "policy_version" in rec:  # the distributed learner's lines
        lag = float(rec["updates"]) - float(rec["policy_version"])
    else:
        lag = nan
    success = float(bool(rec["success"])) if "success" in rec else nan
    return float(rec["return_ext"]), success, lag, float(rec.get("time", nan))


def first_episodes(run: Run, episodes: int) -> Run:
    """`run` cut to its first `episodes` training episodes and the test trials taken by then."""
    keep = run.eval_episodes <= episodes
    return dataclasses.replace(
        run,
        eval_episodes=run.eval_episodes[keep],
        eval_returns=run.eval_returns[keep],
        train_returns=run.train_returns[:episodes],
        train_success=run.train_success[:episodes],
        train_lag=run.train_lag[:episodes],
        train_times=run.train_times[:episodes],
    )


def mean_curve(runs: Sequence[Run]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x (training episodes), mean and std over the runs that have a test trial at x."""
    by_x: dict[int, list[float]] = defaultdict(list)
    for run in runs:
        for x, y in zip(run.eval_episodes, run.eval_returns, strict=True):
            by_x[int(x)].append(float(y))
    xs = np.array(sorted(by_x), dtype=np.int64)
    return (
        xs,
        np.array([np.mean(by_x[x]) for x in xs]),
        np.array([np.std(by_x[x]) for x in xs]),
    )


def learning_stats(run: Run, last: int = FINAL_EPISODES) -> tuple[float, float]:
    """Table 2: (learning speed, final performance) of one run."""
    if len(run.train_returns) == 0:
        raise ConfigError(f"{run.path}: no training episodes in metrics.jsonl")
    return float(run.train_returns.mean()), float(run.train_returns[-last:].mean())


def group(runs: Sequence[Run]) -> dict[tuple[str, str], dict[str, list[Run]]]:
    """setting → algorithm (paper order) → its runs."""
    groups: dict[tuple[str, str], dict[str, list[Run]]] = defaultdict(dict)
    for run in sorted(runs, key=lambda r: (r.setting, list(ALGOS).index(r.algo), r.seed)):
        groups[run.setting].setdefault(run.algo, []).append(run)
    return dict(groups)


def tests_mean(run: Run, start: int) -> float | None:
    """The mean test-trial return of `run` from training episode `start` on; None without one."""
    returns = run.eval_returns[run.eval_episodes >= start]
    return float(returns.mean()) if len(returns) else None


def stays_above_from(runs: Sequence[Run], threshold: float) -> int | None:
    """The first test episode from which the mean curve of `runs` stays ≥ `threshold` to its
    end; None when its last point is below."""
    xs, mean, _ = mean_curve(runs)
    below = np.flatnonzero(mean < threshold)
    start = below[-1] + 1 if len(below) else 0
    return int(xs[start]) if start < len(xs) else None


def logged_mean(xs: np.ndarray) -> float:
    """The mean of the values a run's lines logged (not NaN); NaN when none did."""
    return float(np.nanmean(xs)) if np.isfinite(xs).any() else float("nan")


def or_dash(x: float, spec: str) -> str:
    """``x`` formatted by ``spec``, or "—" where the lines did not hold it (NaN)."""
    return format(x, spec) if np.isfinite(x) else "—"


def _cell(values: Sequence[float]) -> str:
    return f"{np.mean(values):.2f} ± {np.std(values):.2f}" if len(values) else "—"


def table(
    groups: dict[tuple[str, str], dict[str, list[Run]]],
    last: int,
    tests_from: int = 0,
    stays_above: float | None = None,
) -> str:
    """Table 2 as text: per setting, a column per algorithm with mean ± std over seeds, and the
    mean test return from episode `tests_from` on (over the runs with a test trial there); with
    `stays_above`, the test from which the mean curve stays at that return or more."""
    lines = []
    for (env, reward), algos in groups.items():
        stats = {a: np.array([learning_stats(r, last) for r in rs]) for a, rs in algos.items()}
        header = f"{env} {reward}".ljust(20) + "".join(f"{ALGOS[a][0]:>18}" for a in algos)
        lines += [header, "seeds".ljust(20) + "".join(f"{len(algos[a]):>18}" for a in algos)]
        for i, name in enumerate(("learning speed", f"final ({last} ep.)")):
            lines.append(name.ljust(20) + "".join(f"{_cell(s[:, i]):>18}" for s in stats.values()))
        tests = [
            [m for r in rs if (m := tests_mean(r, tests_from)) is not None] for rs in algos.values()
        ]
        lines.append(
            f"tests from {tests_from:,}".ljust(20) + "".join(f"{_cell(t):>18}" for t in tests)
        )
        if stays_above is not None:
            starts = [stays_above_from(rs, stays_above) for rs in algos.values()]
            cells = "".join(f"{'—' if x is None else f'{x:,}':>18}" for x in starts)
            lines.append(f"mean ≥ {stays_above:g} from".ljust(20) + cells)
        lines.append("")
    return "\n".join(lines)


def per_run_table(runs: Sequence[Run], tests_from: int = 0) -> str:
    """A line per run: tests and training success from episode `tests_from` on, mean policy lag,
    wall-clock from its first to its last training episode ("—" for what it did not log)."""

    head = ["run", "algo", "seed", "episodes", f"tests from {tests_from:,}", "train success %"]
    rows = [[*head, "policy lag", "wall (s)"]]
    for run in runs:
        tests = tests_mean(run, tests_from)
        times = run.train_times[np.isfinite(run.train_times)]
        rows.append(
            [
                str(run.path),
                ALGOS[run.algo][0],
                str(run.seed),
                f"{len(run.train_returns):,}",
                "—" if tests is None else f"{tests:.2f}",
                or_dash(100 * logged_mean(run.train_success[tests_from:]), ".0f"),
                or_dash(logged_mean(run.train_lag), ".1f"),
                or_dash(times[-1] - times[0] if len(times) else float("nan"), ",.0f"),
            ]
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = ("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)) for row in rows)
    return "\n".join(line.rstrip() for line in lines)


def plot(groups: dict[tuple[str, str], dict[str, list[Run]]], out: Path, dpi: int) -> None:
    """Fig. 5: one panel per setting, mean ± std over seeds per algorithm; written to ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    w, h = PANEL_INCHES
    fig, axes = plt.subplots(1, len(groups), figsize=(w * len(groups), h), squeeze=False)
    for ax, ((env, reward), algos) in zip(axes[0], groups.items(), strict=True):
        for algo, runs in algos.items():
            label, colour = ALGOS[algo]
            x, mean, std = mean_curve(runs)
            ax.plot(x, mean, "o-", ms=3, color=colour, label=f"{label} (n={len(runs)})")
            ax.fill_between(x, mean - std, mean + std, color=colour, alpha=0.2, linewidth=0)
        ax.set(title=f"{env}, {reward} reward", xlabel="training episodes", ylabel="mean return")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)


def parser() -> argparse.ArgumentParser:
    p = ListFileParser(
        prog="icac-plot",
        description="Learning curves like the paper's Fig. 5 (test-trial mean return against "
        "training episodes, mean ± std over seeds, one line per algorithm, one panel per env and "
        "reward) and its Table 2 statistics (learning speed, final performance), printed.",
    )
    p.add_argument(
        "run_dirs",
        nargs="+",
        type=Path,
        metavar="RUN_DIR",
        help=RUN_DIRS_HELP,
    )
    p.add_argument("-o", "--output", type=Path, default=Path("learning_curves.png"), metavar="PNG")
    p.add_argument("--dpi", type=int, default=100, help="(default: %(default)s)")
    p.add_argument(
        "--last",
        type=int,
        default=FINAL_EPISODES,
        metavar="N",
        help="training episodes of 'final performance' (default: %(default)s, as Table 2)",
    )
    p.add_argument(
        "--tests-from",
        type=int,
        default=0,
        metavar="E",
        help="the 'tests from' row: mean test-trial return from training episode E on "
        "(default: %(default)s, every test trial)",
    )
    p.add_argument(
        "--stays-above",
        type=float,
        metavar="T",
        help="add a row: the test (training episodes) from which each algorithm's mean curve "
        "stays at return T or more to its end ('—' where its last point is below)",
    )
    p.add_argument(
        "--episodes",
        type=int,
        metavar="N",
        help="use each run's first N training episodes and the test trials taken by then, "
        "for runs of different lengths (default: all of each run)",
    )
    p.add_argument(
        "--per-run",
        action="store_true",
        help="also print a line per run: tests and training success from --tests-from on, mean "
        "policy lag (updates when stored − the acting policy's version) and wall-clock",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.last < 1 or args.dpi < 1 or (args.episodes is not None and args.episodes < 1):
        print("icac-plot: --last, --dpi and --episodes must be at least 1", file=sys.stderr)
        return 2
    if args.stays_above is not None and not np.isfinite(args.stays_above):
        print(f"icac-plot: --stays-above must be a finite return, not {args.stays_above}",
              file=sys.stderr)  # fmt: skip
        return 2
    try:
        runs = [load_run(d) for d in args.run_dirs]
        if args.episodes is not None:
            for run in runs:
                if len(run.train_returns) < args.episodes:
                    have = f"{len(run.train_returns):,} training episodes"
                    print(f"icac-plot: note: {run.path} has {have}, fewer than --episodes "
                          f"{args.episodes:,}", file=sys.stderr)  # fmt: skip
            runs = [first_episodes(run, args.episodes) for run in runs]
        groups = group(runs)
        text = table(groups, args.last, args.tests_from, args.stays_above)
        if args.per_run:
            ordered = [r for algos in groups.values() for rs in algos.values() for r in rs]
            text += "\n" + per_run_table(ordered, args.tests_from) + "\n"
    except ConfigError as err:
        print(f"icac-plot: {err}", file=sys.stderr)
        return 2
    print(text)
    plot(groups, args.output, args.dpi)
    print(f"icac-plot: wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
