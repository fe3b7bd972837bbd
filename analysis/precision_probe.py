"""Where does bf16 change a Deep CACLA / ICAC update? bf16 against fp32 on a run's own replay.

The run's learner is rebuilt as it stopped (replay from RUN_DIR/episodes.log, networks and
optimiser state from its checkpoint; services/learner.py resumes the same way). On --batches
PER minibatches (β = 1) the critic's forward pass runs under both precisions and the script
prints how often sign(δ) agrees, how far δ, φ and the actor's output move, and, on the
encoder's parameters, how the gradients of the value loss (Eq. 6) and of the reconstruction
loss (Eq. 5, ×λ) under bf16 line up with fp32's; "value part of the joint gradient" is the
joint loss's gradient minus the reconstruction loss's, both under bf16, which shows whether the
smaller term survives the sum. Nothing is trained.

    OMP_NUM_THREADS=1 .venv/bin/python analysis/precision_probe.py runs/grid/reach-sparse-icac-s5
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from cores import build_cores

from icac.agent.cacla import CaclaLearner
from icac.agent.learner_core import LearnerCore
from icac.agent.networks import to_device
from icac.agent.replay import Batch
from icac.services.checkpoint import load_checkpoint
from icac.services.config import ConfigError, load_run_config
from icac.services.episode_log import LOG_NAME, EpisodeLog
from icac.services.learner import scored_from_record


def rebuild(run_dir: Path) -> tuple[LearnerCore, np.ndarray]:
    """The run's LearnerCore at its last checkpoint, with the replay it had there, and the
    degrees of one action unit per joint."""
    cfg = load_run_config(run_dir)
    _, learner, actor = build_cores(cfg, cfg.agent)
    if not isinstance(learner.algo, CaclaLearner):
        raise ConfigError(
            f"{run_dir}: algo {cfg.agent.algo!r} has no CAE; use an icac or cacla run"
        )
    ckpt = load_checkpoint(run_dir / "checkpoints")
    if ckpt is None:
        raise ConfigError(f"{run_dir}: no checkpoint in checkpoints/")
    log = EpisodeLog(run_dir)
    try:
        for index, record in enumerate(log):
            if index == int(ckpt["stored_episodes"]):
                break
            learner.store(scored_from_record(record))
    finally:
        log.close()
    learner.load_state_dict(ckpt["core"])
    return learner, actor.action_scale_deg


def _under(algo: CaclaLearner, precision: str, fn: Callable[[], torch.Tensor]) -> torch.Tensor:
    algo.cfg.precision = precision
    return fn()


def probe_batch(algo: CaclaLearner, batch: Batch, scale_deg: np.ndarray) -> dict[str, float]:
    """The figures of one minibatch (module doc); `scale_deg`: degrees of one action unit."""
    x, next_x = algo.images(batch.obs), algo.images(batch.next_obs)
    rewards = to_device(batch.rewards, algo.device)
    dones = to_device(batch.dones, algo.device)
    weights = to_device(batch.weights, algo.device)
    lam = algo.cfg.cae.recon_weight
    y = _under(algo, "fp32", lambda: algo.td_target(rewards, next_x, dones))
    out: dict[str, float] = {}
    with torch.no_grad():
        phi32, _, td32 = _under(algo, "fp32", lambda: algo._critic_terms_eager(x, y))
        phi16, _, td16 = _under(algo, "bf16", lambda: algo._critic_terms_eager(x, y))
        out["sign_agrees"] = ((td32 > 0) == (td16 > 0)).float().mean().item()
        out["td_moves"] = (td16 - td32).abs().mean().item()
        out["td_median"] = td32.abs().median().item()
        out["phi_moves"] = (
            ((phi16 - phi32).norm(dim=1) / phi32.norm(dim=1).clamp(min=1e-8)).mean().item()
        )
        moved = (algo.actor(phi16) - algo.actor(phi32)).abs().cpu().numpy()
        out["actor_moves_deg"] = float((moved * scale_deg).mean())

    def grad(precision: str, c: float, v: float) -> torch.Tensor:
        def loss() -> torch.Tensor:
            _, loss_c, td = algo._critic_terms_eager(x, y)
            return (weights * (c * lam * loss_c + v * td.pow(2))).mean()

        algo.critic_opt.zero_grad(set_to_none=True)
        _under(algo, precision, loss).backward()
        return torch.cat([p.grad.flatten().clone() for p in algo.encoder.parameters()])

    cos = torch.nn.functional.cosine_similarity
    gv32, gc32 = grad("fp32", 0, 1), grad("fp32", 1, 0)
    gv16, gc16, gt16 = grad("bf16", 0, 1), grad("bf16", 1, 0), grad("bf16", 1, 1)
    algo.critic_opt.zero_grad(set_to_none=True)
    out["value_over_recon"] = (gv32.norm() / gc32.norm()).item()
    out["cos_value"] = cos(gv16, gv32, 0).item()
    out["cos_recon"] = cos(gc16, gc32, 0).item()
    out["cos_value_in_joint"] = cos(gt16 - gc16, gv32, 0).item()
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "run_dir", type=Path, help=f"a run directory (config.json, {LOG_NAME}, checkpoints/)"
    )
    p.add_argument("--batches", type=int, default=20, help="minibatches to probe (default 20)")
    p.add_argument("--seed", type=int, default=0, help="seed of the minibatch draws")
    args = p.parse_args(argv)
    try:
        learner, scale_deg = rebuild(args.run_dir)
    except (ConfigError, FileNotFoundError) as err:
        print(f"precision_probe: {err}", file=sys.stderr)
        return 2
    algo = learner.algo
    assert isinstance(algo, CaclaLearner)  # rebuild refused the others
    precision, batch_size = algo.cfg.precision, algo.cfg.optim.batch_size
    rng = np.random.default_rng(args.seed)
    rows = [
        probe_batch(algo, learner.replay.sample(batch_size, 1.0, rng), scale_deg)
        for _ in range(args.batches)
    ]
    algo.cfg.precision = precision
    mean = {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}
    print(f"{args.run_dir}: {learner.updates} updates, {len(learner.replay)} transitions, "
          f"{args.batches} minibatches; bf16 against fp32:")  # fmt: skip
    print(f"  sign(δ) agrees on {mean['sign_agrees']:.3f} of samples; |Δδ| {mean['td_moves']:.4f} "
          f"(median |δ| {mean['td_median']:.3f}); ‖Δφ‖/‖φ‖ {mean['phi_moves']:.4f}; "
          f"|ΔAc(φ)| {mean['actor_moves_deg']:.3f}°")  # fmt: skip
    print(f"  encoder gradients: value/reconstruction norm {mean['value_over_recon']:.2f}; cosine "
          f"with fp32: value {mean['cos_value']:.4f}, reconstruction {mean['cos_recon']:.4f}, "
          f"value part of the joint gradient {mean['cos_value_in_joint']:.4f}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
