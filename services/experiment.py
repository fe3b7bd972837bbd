"""``icac-experiment``: the paper's protocol over a grid of algorithm × reward × seed.

Each cell is one run of the real distributed system (``icac-run``, a child process: a learner and
N sim workers) in its own directory ``OUT/<env>-<reward>-<algo>-s<seed>``. A finished cell (its
learner wrote the ``finished`` event for at least ``--episodes``) is skipped, a started one is
resumed and a finished one given a larger ``--episodes`` is extended (trained on from its last
checkpoint), so the command can be stopped and run again. ``--jobs`` cells run at a time; a cell
is claimed by a lock file in its directory, so copies of the command on one grid share it out.
At the end ``icac-plot`` draws the learning curves and prints the Table 2 statistics.
"""

from __future__ import annotations

import argparse
import contextlib
import itertools
import os
import signal
import subprocess
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

from icac.services import launcher, plot, run_lock
from icac.services.cli_common import StopFlag
from icac.services.metrics import read_metrics

CLAIM_NAME = "experiment.lock"


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="icac-experiment",
        description="Run the paper's comparison (Sec. 3.2): every algorithm × reward × seed "
        "through the distributed system, one run directory each, resumable; then plot the "
        "learning curves (Fig. 5) and print the Table 2 statistics.",
    )
    p.add_argument("--out", type=Path, required=True, help="directory holding one run dir per cell")
    p.add_argument("--env", choices=["reach", "grasp", "dot"], default="reach")
    p.add_argument(
        "--algos", nargs="+", choices=["icac", "cacla", "ddpg"], default=["icac", "cacla", "ddpg"]
    )
    p.add_argument("--rewards", nargs="+", choices=["dense", "sparse"], default=["dense", "sparse"])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument(
        "--episodes",
        type=int,
        default=10_000,
        help="training episodes per run (default: %(default)s, as the paper); a cell finished "
        "with fewer is extended: trained on from its last checkpoint to this many",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=1,
        help="sim workers per run (default: 1, Algorithm 1's loop: every episode acted with the "
        "policy trained on the one before; with N sync workers each acts N - 1 updates behind, "
        "which tested lower on sparse reach, docs/results.md)",
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=1,
        help="cells run at a time (default: %(default)s); with more than one, each run's own "
        "progress lines go to RUN_DIR/logs/icac-run.log and a summary of the running cells is "
        "printed every --progress-every seconds. Several copies of the same command can also "
        "share a grid: a cell one of them runs is skipped by the others",
    )
    p.add_argument(
        "--progress-every",
        type=float,
        default=60.0,
        metavar="S",
        help="seconds between the running cells' summaries with --jobs > 1 (default: %(default)s)",
    )
    p.add_argument("--preset", choices=["paper", "quick", "tiny"], default="quick")
    p.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="FILE",
        help="JSON overrides applied to every run",
    )
    p.add_argument(
        "--plot",
        type=Path,
        default=None,
        metavar="PNG",
        help="learning-curve figure (default: OUT/learning_curves.png)",
    )
    return p


def cell_dir(out: Path, env: str, reward: str, algo: str, seed: int) -> Path:
    return out / f"{env}-{reward}-{algo}-s{seed}"


def finished_at(run_dir: Path) -> int:
    """The budget the learner last finished (stored it and ran its last test trial); 0: none."""
    path = run_dir / "metrics.jsonl"
    if not path.exists():
        return 0
    ends = [
        r for r in read_metrics(path) if r.get("kind") == "event" and r.get("what") == "finished"
    ]
    return max((int(r.get("episodes", 0)) for r in ends), default=0)


def finished(run_dir: Path, episodes: int) -> bool:
    """The cell has run ``episodes`` training episodes (or more) to its end."""
    return finished_at(run_dir) >= episodes


@dataclass
class Cell:
    """One grid cell: its run directory and, once started, its ``icac-run`` process."""

    label: str
    run_dir: Path
    reward: str
    algo: str
    seed: int
    claim: contextlib.ExitStack = field(default_factory=contextlib.ExitStack)
    proc: subprocess.Popen | None = None
    started: float = 0.0
    progress: launcher.Progress = field(default_factory=launcher.Progress)


def launcher_argv(args: argparse.Namespace, cell: Cell, resume: bool) -> list[str]:
    return [
        "--run-dir", str(cell.run_dir), "--env", args.env, "--reward", cell.reward,
        "--algo", cell.algo, "--seed", str(cell.seed), "--preset", args.preset,
        "--episodes", str(args.episodes),
        "--workers", str(args.workers), "--rerun", "off",
        *(["--config", str(args.config)] if args.config else []),
        *(["--resume"] if resume else []),
    ]  # fmt: skip


def start(cell: Cell, args: argparse.Namespace) -> str:
    """Claim the cell and start its ``icac-run``: "started", or (with a note) "in use" when
    another process has it, "finished" when another finished it meanwhile.

    With --jobs > 1 the run's own progress lines go to RUN_DIR/logs/icac-run.log, not the terminal.
    """
    try:
        cell.claim.enter_context(run_lock.hold(cell.run_dir, wait_s=0.0, name=CLAIM_NAME))
        run_lock.check_free(cell.run_dir)  # a learner started by hand (icac-run --resume)
    except run_lock.RunDirInUse as err:
        cell.claim.close()
        who = f"pid {err.pid}" if err.pid >= 0 else "another process"
        print(f"icac-experiment: {cell.label}: in use by {who}, skipped", flush=True)
        return "in use"
    done = finished_at(cell.run_dir)
    if done >= args.episodes:  # another icac-experiment finished it meanwhile
        cell.claim.close()
        print(f"icac-experiment: {cell.label}: finished earlier, skipped", flush=True)
        return "finished"
    resume = (cell.run_dir / "config.json").exists()
    what = f"extending ({done:,} episodes done)" if done else "resuming" if resume else "starting"
    print(f"icac-experiment: {cell.label}: {what}", flush=True)
    quiet, out = args.jobs > 1, None
    if quiet:
        (cell.run_dir / "logs").mkdir(parents=True, exist_ok=True)
        out = cell.claim.enter_context((cell.run_dir / "logs" / "icac-run.log").open("ab"))
    cell.proc = subprocess.Popen(
        [sys.executable, "-m", "icac.services.launcher", *launcher_argv(args, cell, resume)],
        stdout=out,
        stderr=subprocess.STDOUT if quiet else None,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    cell.started = time.monotonic()
    return "started"


def progress_lines(running: list[Cell], episodes: int) -> list[str]:
    lines = []
    for cell in running:
        cell.progress.read(cell.run_dir / "metrics.jsonl")
        lines.append(
            f"  {cell.run_dir.name} "
            + cell.progress.line(time.monotonic() - cell.started, episodes)
        )
    return lines


def run_cells(
    queue: deque[Cell], args: argparse.Namespace, stop: StopFlag
) -> tuple[list[tuple[Cell, int]], int]:
    """Run the queued cells, --jobs at a time, until done, a failure or a signal; the failed
    cells with their exit codes, and how many cells another process held."""
    running: list[Cell] = []
    failed: list[tuple[Cell, int]] = []
    skipped, signalled, last_progress = 0, False, time.monotonic()
    while queue or running:
        while queue and len(running) < args.jobs and not stop() and not failed:
            cell = queue.popleft()
            status = start(cell, args)
            if status == "started":
                running.append(cell)
            skipped += status == "in use"
        if stop() or failed:
            queue.clear()  # a failure starts nothing new; the running cells go on
        time.sleep(0.2)
        for cell in [c for c in running if c.proc.poll() is not None]:
            running.remove(cell)
            cell.claim.close()
            code, took = cell.proc.returncode, time.monotonic() - cell.started
            if code == 0:
                print(f"icac-experiment: {cell.label}: done in {took:.0f} s", flush=True)
            elif not stop():
                failed.append((cell, code))
                print(
                    f"icac-experiment: {cell.label} ended with {code} after {took:.0f} s; "
                    f"see {cell.run_dir / 'logs'}",
                    file=sys.stderr,
                    flush=True,
                )
        if stop() and not signalled:  # a Ctrl-C reached the launchers already, a kill did not
            for cell in running:
                cell.proc.send_signal(signal.SIGTERM)
            signalled = True
        due = time.monotonic() - last_progress >= args.progress_every
        if not stop() and args.jobs > 1 and running and due:
            print("\n".join(progress_lines(running, args.episodes)), flush=True)
            last_progress = time.monotonic()
    return failed, skipped


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.jobs < 1 or args.workers < 1 or args.episodes < 1:
        print(
            "icac-experiment: --jobs, --workers and --episodes must be at least 1", file=sys.stderr
        )
        return 2
    grid = list(itertools.product(args.rewards, args.algos, args.seeds))
    args.out.mkdir(parents=True, exist_ok=True)
    run_dirs, queue = [], deque()
    for n, (reward, algo, seed) in enumerate(grid, 1):
        run_dir = cell_dir(args.out, args.env, reward, algo, seed)
        run_dirs.append(run_dir)
        label = f"[{n}/{len(grid)}] {run_dir.name}"
        if finished(run_dir, args.episodes):
            print(f"icac-experiment: {label}: finished earlier, skipped")
        else:
            queue.append(Cell(label, run_dir, reward, algo, seed))
    stop = StopFlag().install()
    failed, skipped = run_cells(queue, args, stop)
    if stop():
        print("icac-experiment: stopped by signal; run the same command to resume", flush=True)
        return 130
    if failed:
        print(
            "icac-experiment: run the same command to resume the cells that did not finish",
            file=sys.stderr,
        )
        return failed[0][1]
    if skipped:
        print(
            f"icac-experiment: {skipped} cell(s) in use by another process were skipped; "
            "run this command again when they are done for the whole grid",
            flush=True,
        )
    started = [d for d in run_dirs if (d / "metrics.jsonl").exists()]
    if not started:
        print("icac-experiment: no cell has metrics yet; nothing to plot", flush=True)
        return 0
    return plot.main([*map(str, started), "-o", str(args.plot or args.out / "learning_curves.png")])


if __name__ == "__main__":
    sys.exit(main())
