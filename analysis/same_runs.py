"""Whether two run directories hold the same run: every episode and test trial, float for float.

Given its seed and config, a one-worker ``transport.sync`` run of the system makes the episodes
and test trials of the in-process loop on the worker's stream (``analysis/in_process.py
--stream worker``; the twenty-first look of docs/results.md). This checks that claim on whole
runs, or that a run repeats itself: training episodes are matched by their count over the
episodes both runs hold, on their extrinsic and intrinsic return, length, success and map size;
test trials on their mean and their return per held-out target. Prints how many matched and
the first differences; exits 0 when all match, 1 when one differs, 2 on bad input. ``--to N``
compares the lines up to N training episodes only (a run resumed from its checkpoint draws its
worker's noise from another stream past the resume: ``docs/system.md``).

    .venv/bin/python analysis/same_runs.py [--to N] IN_PROCESS_RUN SYSTEM_RUN
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from icac.services.config import ConfigError
from icac.services.metrics import episode_length, read_metrics
from icac.services.plot import metrics_file

EPISODE_FIELDS = ("return_ext", "return_int", "success", "itm_nodes")  # and the length
SHOWN = 5  # differences printed


def lines_by_episodes(
    run_dir: Path, to: int | None = None
) -> tuple[dict[int, dict], dict[int, dict]]:
    """The run's episode lines and test-trial lines (up to ``to`` episodes), keyed by episodes."""
    episodes, trials = {}, {}
    for rec in read_metrics(metrics_file(run_dir)):
        key = rec.get("episodes")
        if not isinstance(key, int) or (to is not None and key > to):
            continue
        if rec.get("kind") in ("episode", "eval"):
            (episodes if rec["kind"] == "episode" else trials)[key] = rec
    return episodes, trials


def episode_view(rec: dict) -> dict[str, Any]:
    """What an episode line says of its episode."""
    return {f: rec.get(f) for f in EPISODE_FIELDS} | {"length": episode_length(rec)}


def trial_view(rec: dict) -> dict[str, Any]:
    """What a test-trial line says of its trial: its mean and its return per target."""
    return {"mean_return": rec.get("mean_return"), "returns": rec.get("returns")}


def differences(
    a: dict[int, dict], b: dict[int, dict], view: Callable[[dict], dict[str, Any]]
) -> tuple[int, list[str]]:
    """Lines both hold, and one message per line where their views differ."""
    shared = sorted(a.keys() & b.keys())
    out = []
    for k in shared:
        va, vb = view(a[k]), view(b[k])
        bad = {f: (va[f], vb[f]) for f in va if va[f] != vb[f]}
        if bad:
            out.append(
                f"at {k} episodes: " + ", ".join(f"{f} {x!r} ≠ {y!r}" for f, (x, y) in bad.items())
            )
    return len(shared), out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run_a", type=Path, metavar="RUN_A")
    p.add_argument("run_b", type=Path, metavar="RUN_B")
    p.add_argument(
        "--to", type=int, metavar="N", help="compare the lines up to N training episodes only"
    )
    args = p.parse_args(argv)
    if args.to is not None and args.to < 1:
        p.error(f"--to must be a number of episodes, 1 or more (got {args.to})")
    try:
        ea, ta = lines_by_episodes(args.run_a, args.to)
        eb, tb = lines_by_episodes(args.run_b, args.to)
    except ConfigError as e:
        print(f"same_runs: {e}", file=sys.stderr)
        return 2
    n_ep, bad_ep = differences(ea, eb, episode_view)
    n_tr, bad_tr = differences(ta, tb, trial_view)
    if not n_ep:
        print("same_runs: the two runs share no training episode", file=sys.stderr)
        return 2
    print(f"training episodes: {n_ep - len(bad_ep)} of {n_ep} shared the same")
    print(f"test trials: {n_tr - len(bad_tr)} of {n_tr} shared the same")
    for line in (bad_ep + bad_tr)[:SHOWN]:
        print("  " + line)
    return 1 if bad_ep or bad_tr else 0


if __name__ == "__main__":
    sys.exit(main())
