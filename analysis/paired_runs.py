"""Two sets of runs paired by seed: how much a variant moves the mean test return.

Each run's mean test-trial return over the trials from episode --from to --to, runs matched by
the seed in their config.json. Prints a markdown table (seed, base, variant, difference), then
the mean difference, its standard error, Student's t with n − 1 degrees of freedom, the
two-sided p, the 95 % confidence interval of the difference and its one-sided 95 % lower bound
(the most the variant can fall short of the base at that confidence): how docs/results.md
compares a variant with the same seeds' base runs; then how many pairs a difference of this
size would need, at this spread, to give p < 0.05 four times in five (the normal
approximation). A seed that only one set has is named and left out.

    .venv/bin/python analysis/paired_runs.py --from 1000 --to 2000 \\
        --base docs/results/runs-eighteenth/arm-mirror750-reach-sparse-icac-s* \\
        --variant docs/results/runs-nineteenth/room25-reach-sparse-icac-s*
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from statistics import NormalDist

import numpy as np

from icac.services.config import ConfigError
from icac.services.list_file_parser import RUN_DIRS_HELP, ListFileParser
from icac.services.plot import first_episodes, load_run, tests_mean

SIMPSON_STEPS = 4000  # intervals of the t density's integral: |error| < 1e-9 for df ≥ 1
ALPHA, POWER = 0.05, 0.80  # the pairs-needed line: two-sided p < 0.05 in four runs of five


def trials_mean(run_dir: Path, start: int, stop: int) -> tuple[int, float]:
    """(seed, mean test return over the trials in [start, stop] episodes) of one run."""
    run = load_run(run_dir)
    mean = tests_mean(first_episodes(run, stop), start)
    if mean is None:
        raise ConfigError(f"{run_dir} has no test trial from {start} to {stop} episodes")
    return run.seed, mean


def by_seed(run_dirs: list[Path], start: int, stop: int) -> dict[int, float]:
    """seed → the run's trials mean; ConfigError when two runs share a seed."""
    means: dict[int, float] = {}
    for run_dir in run_dirs:
        seed, mean = trials_mean(run_dir, start, stop)
        if seed in means:
            raise ConfigError(f"two runs of seed {seed} in one set (the second: {run_dir})")
        means[seed] = mean
    return means


def t_two_sided_p(t: float, df: int) -> float:
    """P(|T| ≥ |t|) for Student's T with ``df`` degrees of freedom (Simpson's rule)."""
    log_norm = math.lgamma((df + 1) / 2) - math.lgamma(df / 2) - 0.5 * math.log(df * math.pi)
    x = np.linspace(0.0, abs(t), SIMPSON_STEPS + 1)
    density = np.exp(log_norm - (df + 1) / 2 * np.log1p(x**2 / df))
    weights = np.ones(SIMPSON_STEPS + 1)
    weights[1:-1:2], weights[2:-1:2] = 4.0, 2.0
    inner = float(np.dot(weights, density)) * (x[1] - x[0]) / 3.0
    return max(0.0, 1.0 - 2.0 * inner)


def t_critical(df: int, alpha: float = ALPHA) -> float:
    """The t with P(|T| ≥ t) = ``alpha`` at ``df`` degrees of freedom (bisection on the p)."""
    low, high = 0.0, 1.0
    while t_two_sided_p(high, df) > alpha:
        low, high = high, 2.0 * high
    for _ in range(60):
        mid = (low + high) / 2
        low, high = (mid, high) if t_two_sided_p(mid, df) > alpha else (low, mid)
    return (low + high) / 2


@dataclass(frozen=True)
class Paired:
    """The paired comparison: per seed (base, variant), and the differences' statistics."""

    pairs: dict[int, tuple[float, float]]
    mean: float
    se: float
    t: float
    p: float
    low: float
    high: float
    floor: float  # the one-sided lower bound: variant − base ≥ floor at 1 − ALPHA


def pair(base: dict[int, float], variant: dict[int, float]) -> Paired:
    """The seeds both sets have, and variant − base over them (needs two or more)."""
    seeds = sorted(base.keys() & variant.keys())
    if len(seeds) < 2:
        raise ConfigError(f"{len(seeds)} seed(s) in both sets; a paired comparison needs two")
    diffs = np.array([variant[s] - base[s] for s in seeds])
    mean, se = float(diffs.mean()), float(diffs.std(ddof=1) / math.sqrt(len(diffs)))
    t = mean / se if se > 0 else math.copysign(math.inf, mean) if mean else 0.0
    p = t_two_sided_p(t, len(seeds) - 1) if math.isfinite(t) else 0.0
    half = t_critical(len(seeds) - 1) * se
    floor = mean - t_critical(len(seeds) - 1, 2 * ALPHA) * se  # P(T ≥ t) = ALPHA, one side
    return Paired(
        {s: (base[s], variant[s]) for s in seeds}, mean, se, t, p, mean - half, mean + half, floor
    )


def pairs_needed(mean: float, sd: float, alpha: float = ALPHA, power: float = POWER) -> float:
    """Pairs for a two-sided paired test at ``alpha`` to find a true ``mean`` difference with
    probability ``power`` when the differences spread by ``sd``: ((z_α/2 + z_power) · sd / mean)²
    (the normal approximation; two at least, as a paired test needs; infinite for no
    difference)."""
    if mean == 0.0:
        return math.inf
    z = NormalDist().inv_cdf(1.0 - alpha / 2) + NormalDist().inv_cdf(power)
    return float(max(2, math.ceil((z * sd / abs(mean)) ** 2)))


def report(result: Paired) -> str:
    """Markdown table of the pairs, then one line of the statistics."""
    lines = ["| seed | base | variant | difference |", "|---|---|---|---|"]
    for seed, (b, v) in result.pairs.items():
        lines.append(f"| {seed} | {b:.2f} | {v:.2f} | {v - b:+.2f} |")
    b_mean = np.mean([b for b, _ in result.pairs.values()])
    v_mean = np.mean([v for _, v in result.pairs.values()])
    lines.append(f"| mean | {b_mean:.2f} | {v_mean:.2f} | {result.mean:+.2f} |")
    higher = sum(v > b for b, v in result.pairs.values())
    n = len(result.pairs)
    lines.append(
        f"\n{n} seeds: variant − base {result.mean:+.2f} ± {result.se:.2f} (standard error), "
        f"t = {result.t:.2f} with {n - 1} degrees of freedom, two-sided p = {result.p:.3f}; "
        f"the variant higher on {higher} of {n}; {1 - ALPHA:.0%} confidence interval of the "
        f"difference [{result.low:+.2f}, {result.high:+.2f}]; one-sided {1 - ALPHA:.0%} bound: "
        f"variant − base ≥ {result.floor:+.2f}"
    )
    sd = result.se * math.sqrt(n)
    needed = pairs_needed(result.mean, sd)
    lines.append(
        f"a true difference of {abs(result.mean):.2f} at this spread (sd {sd:.2f}) needs "
        f"{needed:g} pairs for p < {ALPHA:g} in {POWER:.0%} of experiments"
    )
    return "\n".join(lines)


def running(result: Paired) -> str:
    """Markdown table of the comparison over the lowest n seeds, for n = 2 up to all of them."""
    lines = [
        f"| seeds | up to seed | variant − base | standard error | {1 - ALPHA:.0%} interval | p |",
        "|---|---|---|---|---|---|",
    ]
    seeds = list(result.pairs)  # in seed order, as pair() builds it
    for n in range(2, len(seeds) + 1):
        part = pair(
            {s: result.pairs[s][0] for s in seeds[:n]}, {s: result.pairs[s][1] for s in seeds[:n]}
        )
        lines.append(
            f"| {n} | {seeds[n - 1]} | {part.mean:+.2f} | {part.se:.2f} "
            f"| [{part.low:+.2f}, {part.high:+.2f}] | {part.p:.3f} |"
        )
    return "\n".join(lines)


def parser() -> argparse.ArgumentParser:
    p = ListFileParser(prog="paired_runs", description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--base",
        type=Path,
        nargs="+",
        required=True,
        help=f"the base set: {RUN_DIRS_HELP}",
    )
    p.add_argument(
        "--variant", type=Path, nargs="+", required=True, help=f"the variant's set: {RUN_DIRS_HELP}"
    )
    p.add_argument("--from", dest="start", type=int, default=0, help="first trial's episodes")
    p.add_argument("--to", dest="stop", type=int, default=10**9, help="last trial's episodes")
    p.add_argument(
        "--running",
        action="store_true",
        help="also the comparison over the lowest 2, 3, … seeds: how it moved as seeds were added",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        base = by_seed(args.base, args.start, args.stop)
        variant = by_seed(args.variant, args.start, args.stop)
        result = pair(base, variant)
    except ConfigError as err:
        print(f"paired_runs: {err}", file=sys.stderr)
        return 2
    for name, only in (
        ("base", base.keys() - variant.keys()),
        ("variant", variant.keys() - base.keys()),
    ):
        if only:
            print(
                f"paired_runs: left out, only in the {name} set: seeds {sorted(only)}",
                file=sys.stderr,
            )
    print(report(result))
    if args.running:
        print("\n" + running(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
