"""Learner update speed: updates/s of the fast paths against plain fp32 eager torch, same networks.

Run: ``.venv/bin/python benchmarks/learner_speed.py [--preset paper] [--rounds 3] [--updates 2]
[--device cuda]``. Each variant is a LearnerCore (PER replay of --replay synthetic transitions,
CACLA update, priority update: the whole `train_step`) built from the same preset with only the
speed knobs changed: precision, channels_last and compile, all on --device. Variants are timed in
interleaved rounds in one process and reported as medians, with the ratio to ``fp32-eager``. The
update's FLOPs (torch's flop counter) and an sgemm rate measured in the same rounds on the same
device say how close to its arithmetic limit each variant runs; on cuda every timed call ends with
torch.cuda.synchronize(). Then every variant applies the same --curve-updates minibatches from the
same initial weights, and the largest gap of its loss curves to fp32 eager is printed.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np
import torch
from bench_common import interleaved, load, machine, median, rate, synthetic_episode
from torch.utils.flop_counter import FlopCounterMode

from icac.agent.cacla import CaclaLearner
from icac.agent.config import AgentConfig
from icac.agent.learner_core import LearnerCore
from icac.agent.networks import resolve_device, resolve_precision
from icac.agent.presets import image_hw, preset
from icac.agent.replay import Batch, ReplayBuffer

KNOBS: dict[str, dict[str, object]] = {
    "fp32-eager": {"precision": "fp32", "channels_last": False, "compile": False},  # baseline
    "channels_last": {"precision": "fp32", "channels_last": True, "compile": False},
    "channels_last+compile": {"precision": "fp32", "channels_last": True, "compile": True},
    "bf16+channels_last": {"precision": "bf16", "channels_last": True, "compile": False},
    "bf16+channels_last+compile": {"precision": "bf16", "channels_last": True, "compile": True},
}
ACTION_DIM, STEPS = 3, 10  # reach: 3 joints, 10-step episodes


def config(args: argparse.Namespace, variant: str) -> AgentConfig:
    knobs = {"algo": "cacla", "device": args.device, **KNOBS[variant]}
    cfg = preset(args.preset, "reach").model_copy(update=knobs)
    cfg.replay.capacity = args.replay
    return cfg


def device_name(device: torch.device) -> str:
    """The device, with the GPU's name on cuda."""
    if device.type == "cuda":
        return f"cuda ({torch.cuda.get_device_name(device)})"
    return "cpu"


def filled_core(cfg: AgentConfig, obs_shape: tuple[int, int, int], n: int) -> LearnerCore:
    """A LearnerCore whose replay holds n synthetic transitions (the same for every variant)."""
    core = LearnerCore(cfg, obs_shape, ACTION_DIM)
    rng = np.random.default_rng(0)
    for _ in range(n // STEPS):
        core.ingest(synthetic_episode(rng, obs_shape, ACTION_DIM, STEPS))
    return core


def synced(fn: Callable[[], object], device: torch.device) -> Callable[[], None]:
    """`fn` followed by torch.cuda.synchronize() on cuda, so the clock sees finished work."""

    def call() -> None:
        fn()
        if device.type == "cuda":
            torch.cuda.synchronize(device)

    return call


def sgemm_gflops(device: torch.device, reps: int = 20) -> float:
    """fp32 matrix multiply rate: a practical ceiling for conv arithmetic on this device."""
    n = 4096 if device.type == "cuda" else 1024  # 1024² is launch overhead on a GPU
    a = torch.randn(n, n, device=device)
    return rate(synced(lambda: a @ a, device), reps) * 2 * n**3 / 1e9


def update_gflop(core: LearnerCore) -> float:
    """FLOPs of one update (convolutions, their backward passes and the dense layers)."""
    batch = core.replay.sample(core.cfg.optim.batch_size, 0.4, np.random.default_rng(1))
    with FlopCounterMode(display=False) as counter:
        core.algo.update(batch)
    return counter.get_total_flops() / 1e9


def fixed_batches(cfg: AgentConfig, obs_shape: tuple[int, int, int], n: int) -> list[Batch]:
    """n minibatches from a uniform-priority replay, drawn once and fed to every variant."""
    replay = ReplayBuffer(20 * STEPS * 11, obs_shape, ACTION_DIM)
    rng = np.random.default_rng(2)
    for _ in range(20 * STEPS):
        ep = synthetic_episode(rng, obs_shape, ACTION_DIM, STEPS)
        replay.add_episode(ep.obs, ep.actions, ep.rewards, ep.terminated)
    return [replay.sample(cfg.optim.batch_size, 1.0, rng) for _ in range(n)]


def loss_curve(cfg: AgentConfig, obs_shape: tuple[int, int, int], batches: list[Batch]) -> dict:
    torch.manual_seed(cfg.seed)  # the same initial weights for every variant
    learner = CaclaLearner(cfg, obs_shape, ACTION_DIM)
    curves: dict[str, list[float]] = {"loss_c": [], "loss_v": [], "loss_a": []}
    for batch in batches:
        _, metrics = learner.update(batch)
        for key, values in curves.items():
            values.append(metrics[key])
    return {k: np.asarray(v) for k, v in curves.items()}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default="paper", choices=["paper", "quick", "tiny"])
    p.add_argument(
        "--variants",
        nargs="+",
        default=None,
        choices=list(KNOBS),
        help="default: the fp32 ones, plus the bf16 ones where the CPU computes bf16 natively",
    )
    p.add_argument("--rounds", type=int, default=3, help="interleaved timing rounds")
    p.add_argument("--updates", type=int, default=2, help="updates per variant per round")
    p.add_argument("--warmup", type=int, default=2, help="untimed updates (compiling happens here)")
    p.add_argument("--replay", type=int, default=5000, help="synthetic transitions per variant")
    p.add_argument("--curve-updates", type=int, default=6, help="0 skips the loss-curve check")
    p.add_argument(
        "--threads", type=int, default=None, help="torch.set_num_threads (default: torch's)"
    )
    p.add_argument("--profile", action="store_true", help="torch.profiler table of one update each")
    p.add_argument("--device", default="auto", choices=["cpu", "cuda", "auto"], help="agent.device")
    args = p.parse_args()
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    device = resolve_device(args.device)
    native_bf16 = resolve_precision("auto", device) == "bf16"
    variants = args.variants or [v for v in KNOBS if native_bf16 or "bf16" not in v]
    variants = ["fp32-eager", *[v for v in variants if v != "fp32-eager"]]
    obs_shape = (*image_hw(args.preset, "reach"), 3)
    print(machine())
    print(
        f"preset {args.preset}: image {obs_shape[0]}x{obs_shape[1]}, batch "
        f"{preset(args.preset, 'reach').optim.batch_size}, PER replay {args.replay}, CACLA update, "
        f"device {device_name(device)}"
    )

    cores: dict[str, LearnerCore] = {}
    for v in variants:
        cores[v] = filled_core(config(args, v), obs_shape, args.replay)
        start = time.perf_counter()
        for _ in range(args.warmup):
            cores[v].train_step()
        print(f"  {v}: {args.warmup} warm-up updates in {time.perf_counter() - start:.1f} s")
    gflop = update_gflop(cores["fp32-eager"])
    candidates = {
        v: (lambda c=c: rate(synced(c.train_step, device), args.updates)) for v, c in cores.items()
    }
    rates = interleaved({**candidates, "sgemm": lambda: sgemm_gflops(device)}, args.rounds)
    for v, c in cores.items():
        failure = c.algo._critic_terms.failure if isinstance(c.algo, CaclaLearner) else None
        if failure:
            print(f"  {v}: torch.compile failed, ran eagerly: {failure[:200]}")
    sgemm = rates.pop("sgemm")
    base = rates["fp32-eager"]
    print(
        f"\n{gflop:.1f} GFLOP per update; sgemm {median(sgemm):.1f} GFLOP/s (median); load {load()}"
    )
    print("ratio and 'of sgemm' are medians of per-round ratios (same round, same load)")
    head = f"{'updates/s':>9} {'s/update':>9} {'ratio':>6} {'GFLOP/s':>8} {'of sgemm':>8}"
    print(f"{'variant':<28} {head}")
    for v, r in rates.items():
        m = median(r)
        ratio = median([x / b for x, b in zip(r, base, strict=True)])
        of_sgemm = median([x * gflop / g for x, g in zip(r, sgemm, strict=True)])
        print(
            f"{v:<28} {m:>9.3f} {1 / m:>9.2f} {ratio:>5.2f}x {m * gflop:>8.1f} "
            f"{of_sgemm:>7.0%}   rounds: {' '.join(f'{x:.3f}' for x in r)}"
        )

    if args.profile:
        for v, core in cores.items():
            with torch.profiler.profile() as prof:
                synced(core.train_step, device)()
            print(f"\nprofile of one update, {v}:")
            sort = "self_device_time_total" if device.type == "cuda" else "self_cpu_time_total"
            print(prof.key_averages().table(sort_by=sort, row_limit=8))
    if args.curve_updates:
        batches = fixed_batches(config(args, "fp32-eager"), obs_shape, args.curve_updates)
        curves = {v: loss_curve(config(args, v), obs_shape, batches) for v in variants}
        print(f"\nloss curves over {args.curve_updates} identical minibatches vs fp32-eager:")
        print(f"{'variant':<28} " + " ".join(f"{k + ' gap':>18}" for k in curves[variants[0]]))
        for v in variants[1:]:
            gaps = [  # the largest gap, relative to the largest value of the fp32 curve
                np.max(np.abs(curves[v][k] - ref)) / max(np.max(np.abs(ref)), 1e-12)
                for k, ref in curves["fp32-eager"].items()
            ]
            print(f"{v:<28} " + " ".join(f"{g:>18.2e}" for g in gaps))
        ref = curves["fp32-eager"]
        print(
            "fp32-eager curve: "
            + ", ".join(f"{k} {v[0]:.4g} → {v[-1]:.4g}" for k, v in ref.items())
        )
    print(f"load at the end: {load()}")


if __name__ == "__main__":
    main()
