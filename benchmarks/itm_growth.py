"""Intrinsic reward cost as Deep ICAC's map grows: µs per scored transition at N nodes.

Run: ``.venv/bin/python benchmarks/itm_growth.py [--nodes 100 1000 3000 6000] [--rounds 5]``.
The ITM grows through training (with the leaky φ ~2,600 nodes after 4,000 reach episodes, see
docs/results.md) and every scored transition matches φ against the whole map. One map is grown
from a seeded stream of wide stimuli (N(0, 4²) per φ unit, e_max 6: most are inserted) and copied
at each size; the copies are then timed in turn, round by round, on stimuli near 50 of their
nodes (the node plus N(0, 0.5²) per unit: none is inserted, so the map keeps its size), after a
pass that gives those nodes their predictors. Timed: `ITM.update` alone, and
`IntrinsicMotivation.episode_rewards` (the map, one predictor Adam step, LP and e_per; T = 6).
Printed: µs per transition (medians over rounds) and the ratio to the smallest map.
"""

from __future__ import annotations

import argparse
import copy
import time

import numpy as np
from bench_common import interleaved, machine, median

from icac.agent.config import IntrinsicConfig, ITMConfig
from icac.agent.intrinsic import IntrinsicMotivation

PHI_DIM, ACTION_DIM, STEPS, HOT = 16, 3, 6, 50


def grown_maps(sizes: list[int], seed: int) -> dict[int, IntrinsicMotivation]:
    """An IntrinsicMotivation (predictors none yet) copied when its map first reaches each size."""
    im = IntrinsicMotivation(IntrinsicConfig(), ITMConfig(), PHI_DIM, ACTION_DIM, seed)
    rng = np.random.default_rng(seed)
    maps = {}
    for size in sorted(sizes):
        while im.num_nodes < size:
            im.itm.update(rng.normal(0.0, 4.0, PHI_DIM))
        maps[size] = copy.deepcopy(im)
    return maps


class Probe:
    """Near-node stimuli for one map, and the two timed calls on them."""

    def __init__(self, im: IntrinsicMotivation, seed: int, episodes: int) -> None:
        self.im, self.episodes = im, episodes
        self.rng = np.random.default_rng(seed)
        hot = self.rng.choice(im.num_nodes, size=min(HOT, im.num_nodes), replace=False)
        self.hot_ids = im.itm.ids[hot]
        for _ in range(4):  # the hot nodes get their predictors before anything is timed
            self.episode_rewards()

    def stimuli(self, n: int) -> np.ndarray:
        rows = np.flatnonzero(np.isin(self.im.itm.ids, self.hot_ids))  # those still on the map
        centres = self.im.itm.nodes[self.rng.choice(rows, size=n)]
        return centres + self.rng.normal(0.0, 0.5, centres.shape)

    def itm_update(self) -> float:
        xs = self.stimuli(self.episodes * STEPS)
        start = time.perf_counter()
        for x in xs:
            self.im.itm.update(x)
        return len(xs) / (time.perf_counter() - start)

    def episode_rewards(self) -> float:
        episodes = [
            (self.stimuli(STEPS + 1), self.rng.uniform(-1, 1, (STEPS, ACTION_DIM)))
            for _ in range(self.episodes)
        ]
        start = time.perf_counter()
        for phis, actions in episodes:
            self.im.episode_rewards(phis, actions)
        return self.episodes * STEPS / (time.perf_counter() - start)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--nodes", type=int, nargs="+", default=[100, 1000, 3000, 6000])
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--episodes", type=int, default=50, help="timed episodes per call")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    if min(args.nodes) < 3 or args.rounds < 1 or args.episodes < 1:
        p.error("need --nodes of 3 or more, --rounds and --episodes of 1 or more")
    print(machine(), flush=True)
    start = time.perf_counter()
    probes = {
        n: Probe(im, args.seed + 1, args.episodes)
        for n, im in grown_maps(args.nodes, args.seed).items()
    }
    print(f"maps grown in {time.perf_counter() - start:.0f} s", flush=True)
    for name in ("itm_update", "episode_rewards"):
        rates = interleaved({n: getattr(pr, name) for n, pr in probes.items()}, args.rounds)
        base = 1e6 / median(rates[min(probes)])
        print(f"\n{name}: µs per transition (median of {args.rounds} rounds)")
        print(f"{'nodes':>7} {'edges':>7} {'µs':>9} {'× smallest':>11}")
        for n, pr in probes.items():
            us = 1e6 / median(rates[n])
            print(f"{pr.im.num_nodes:>7} {len(pr.im.itm.edges):>7} {us:>9.1f} {us / base:>11.2f}")
    print(f"\n{machine()}")


if __name__ == "__main__":
    main()
