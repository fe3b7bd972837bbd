"""Can the CAE alone find the reach target? Reconstruction-only training, probed as it goes.

Trains the encoder and decoder of a preset on L_c (Eq. 5) alone — no value loss, no RL — on
rendered reach frames (random targets, random arm poses), Adam at the critic's learning rate, and
prints every --every updates the φ units alive, L_c on probe frames and the held-out R² of linear
probes φ → target xy and φ → gripper xy. `--target-radius` redraws the target at another size:
this is how we found that a 2 cm target (2×2 pixels at 48×48) is never encoded and a 5 cm one is.
Each `--variant` (agent overrides) trains from the same seed on the same frames; the decoder
starts as the learner's does (`cae.output_bias`).

    .venv/bin/python analysis/cae_probe.py --updates 2000 --target-radius 0.02
    .venv/bin/python analysis/cae_probe.py --updates 2000
    .venv/bin/python analysis/cae_probe.py --variant base '{}' \\
        --variant phi32 '{"cae": {"phi_dim": 32}}'
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import torch
from phi_stats import active_units, probe_frames, probe_r2
from variants import add_variant_argument, agent_variants

from icac.agent.config import AgentConfig
from icac.agent.networks import Decoder, Encoder, autocast, to_float_nchw
from icac.services.config import build_config

PROBE = 600  # the first frames rendered are probed, never trained on


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="cae_probe", description=__doc__.split("\n\n")[0])
    p.add_argument("--updates", type=int, default=2000)
    p.add_argument("--every", type=int, default=250)
    p.add_argument("--preset", choices=["paper", "quick"], default="quick")
    p.add_argument("--target-radius", type=float, default=None, help="m (default: the env's)")
    p.add_argument("--frames", type=int, default=3000, help=f"frames rendered ({PROBE} probe)")
    p.add_argument("--seed", type=int, default=0)
    add_variant_argument(p)
    args = p.parse_args(argv)
    if args.frames <= PROBE:
        p.error(f"--frames must exceed the {PROBE} probe frames")
    cfg = build_config(
        preset_name=args.preset, env="reach", reward="sparse", algo="icac", seed=args.seed
    )
    obs, targets, grippers = probe_frames(cfg.env, args.frames, args.seed + 1, args.target_radius)
    probe, train = to_float_nchw(obs[:PROBE]), obs[PROBE:]
    targets, grippers = targets[:PROBE], grippers[:PROBE]
    print(f"{'variant':<14}{'updates':>8}{'alive':>6}{'L_c':>10}{'R² target':>10}"
          f"{'R² gripper':>11}")  # fmt: skip
    for name, agent in agent_variants(args, cfg):
        train_cae(name, agent, cfg.obs_shape, (probe, targets, grippers), train, args)
    return 0


def train_cae(
    name: str,
    agent: AgentConfig,
    obs_shape: tuple[int, int, int],
    probe: tuple[torch.Tensor, np.ndarray, np.ndarray],
    train: np.ndarray,
    args: argparse.Namespace,
) -> None:
    """L_c alone for args.updates minibatches of `train`, a table row every args.every."""
    frames, targets, grippers = probe
    torch.manual_seed(args.seed)
    encoder, decoder = Encoder(agent.cae, obs_shape), Decoder(agent.cae, obs_shape)
    params = [*encoder.parameters(), *decoder.parameters()]
    opt = torch.optim.Adam(params, lr=agent.optim.lr_critic)
    rng, cpu = np.random.default_rng(args.seed), torch.device("cpu")
    for update in range(args.updates + 1):
        if update % args.every == 0:
            with torch.no_grad():
                phi = encoder(frames)
                loss_c = (decoder(phi) - frames).pow(2).mean().item()
            phi_np = phi.numpy()
            print(f"{name:<14}{update:>8}{active_units(phi_np):>6}{loss_c:>10.5f}"
                  f"{probe_r2(phi_np, targets):>10.3f}"
                  f"{probe_r2(phi_np, grippers):>11.3f}", flush=True)  # fmt: skip
        x = to_float_nchw(train[rng.integers(len(train), size=agent.optim.batch_size)])
        if update == 0 and agent.cae.output_bias == "data_mean":
            decoder.start_at_mean(x)  # as the learner does before its first step
        with autocast(agent, cpu):
            recon = decoder(encoder(x))
        loss = (recon.float() - x).pow(2).mean()  # Eq. 5, mean over pixels
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()


if __name__ == "__main__":
    sys.exit(main())
