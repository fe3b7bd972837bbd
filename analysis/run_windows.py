"""Each run's test trials window by window: the per-window table of docs/results.md.

For every RUN_DIR one markdown row: the mean test-trial return over each window of training
episodes (both ends included) with how many of its trials reached --threshold; then Deep ICAC's
map size (ITM nodes) at each window's end, and over the run's last --last training episodes the
intrinsic reward per step and the training success. A window the run did not reach shows "—".

    .venv/bin/python analysis/run_windows.py RUN_DIR...
    .venv/bin/python analysis/run_windows.py --windows 1000-2000,2000-4000 --threshold 8 RUN_DIR...
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

from icac.services.config import ConfigError
from icac.services.list_file_parser import RUN_DIRS_HELP, ListFileParser
from icac.services.metrics import episode_length, read_metrics
from icac.services.plot import Run, load_run, logged_mean, metrics_file, or_dash

DEFAULT_WINDOWS = "1000-2000,2000-4000,4000-6000,6000-8000,8000-10000"


@dataclass(frozen=True)
class Tail:
    """What the episode lines hold beyond icac-plot's Run: map sizes and intrinsic reward."""

    nodes: dict[int, int]  # training episodes → ITM nodes after that episode (Deep ICAC only)
    rint_per_step: float  # over the last episodes; NaN where the lines lack it


def parse_windows(text: str) -> list[tuple[int, int]]:
    """'1000-2000,2000-4000' → [(1000, 2000), (2000, 4000)]; ConfigError on a bad window."""
    windows = []
    for part in text.split(","):
        try:
            start, stop = (int(x) for x in part.split("-"))
        except ValueError:
            raise ConfigError(f"window {part!r} is not START-STOP (e.g. 1000-2000)") from None
        if not 0 <= start <= stop:
            raise ConfigError(f"window {part!r} needs 0 ≤ START ≤ STOP")
        windows.append((start, stop))
    return windows


def read_tail(run_dir: Path, last: int) -> Tail:
    """ITM nodes per episode and r_int per step over the last ``last`` episodes."""
    episodes = {}
    for rec in read_metrics(metrics_file(run_dir)):
        if rec.get("kind") == "episode" and isinstance(rec.get("episodes"), int):
            episodes[rec["episodes"]] = rec
    tail = [episodes[k] for k in sorted(episodes)][-last:]
    nodes = {k: r["itm_nodes"] for k, r in episodes.items() if isinstance(r.get("itm_nodes"), int)}
    steps = sum(episode_length(r) or 0 for r in tail)
    rint = sum(r.get("return_int", math.nan) for r in tail)
    return Tail(nodes=nodes, rint_per_step=rint / steps if steps else math.nan)


def window_cell(run: Run, start: int, stop: int, threshold: float) -> str:
    """'mean (k/n)' of the run's test trials in [start, stop]; '—' if it has none there."""
    keep = (run.eval_episodes >= start) & (run.eval_episodes <= stop)
    returns = run.eval_returns[keep]
    if returns.size == 0:
        return "—"
    return f"{returns.mean():.2f} ({int((returns >= threshold).sum())}/{returns.size})"


def nodes_cell(tail: Tail, windows: list[tuple[int, int]]) -> str:
    """ITM nodes at each window's end the run reached ('—' for a run without a map)."""
    ends = [stop for _, stop in windows if stop in tail.nodes]
    return ", ".join(str(tail.nodes[e]) for e in ends) if ends else "—"


def table(runs: list[Path], windows: list[tuple[int, int]], threshold: float, last: int) -> str:
    """The markdown table: one row per run."""
    spans = [f"{a}–{b}" for a, b in windows]
    head = ["run", "episodes", *spans, "ITM nodes at the ends", f"r_int/step, last {last}"]
    head.append(f"training success, last {last}")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for run_dir in runs:
        run, tail = load_run(run_dir), read_tail(run_dir, last)
        cells = [Path(run_dir).name, str(run.train_returns.size)]
        cells += [window_cell(run, a, b, threshold) for a, b in windows]
        rint = tail.rint_per_step if run.algo == "icac" else math.nan  # only ICAC has r_int
        cells += [
            nodes_cell(tail, windows),
            or_dash(rint, ".2f"),
            or_dash(logged_mean(run.train_success[-last:]), ".0%"),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + f"\n\n(k/n): k of the window's n test trials at {threshold:g} or more"


def parser() -> argparse.ArgumentParser:
    p = ListFileParser(prog="run_windows", description=__doc__.split("\n\n")[0])
    p.add_argument(
        "runs",
        type=Path,
        nargs="+",
        metavar="RUN_DIR",
        help=RUN_DIRS_HELP,
    )
    p.add_argument(
        "--windows", default=DEFAULT_WINDOWS, help=f"START-STOP,... (default {DEFAULT_WINDOWS})"
    )
    p.add_argument("--threshold", type=float, default=8.0, help="a trial's return to count")
    p.add_argument("--last", type=int, default=1000, help="training episodes at the run's end")
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        if args.last < 1:
            raise ConfigError(f"--last must be 1 or more, not {args.last}")
        print(table(args.runs, parse_windows(args.windows), args.threshold, args.last))
    except ConfigError as err:
        print(f"run_windows: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
