"""Options the in-process analysis scripts share: the run (reward, algo, preset, seed) and
`--variant NAME JSON`, agent-config overrides run side by side."""

from __future__ import annotations

import argparse
import json

from icac.agent.config import AgentConfig
from icac.services.config import RunConfig, build_config, deep_merge


def add_run_arguments(
    p: argparse.ArgumentParser, algo: str, algos: tuple[str, ...] = ("icac", "cacla")
) -> None:
    """--reward, --algo (one of `algos`, default `algo`), --preset and --seed of a run."""
    p.add_argument("--reward", choices=["dense", "sparse"], default="sparse")
    p.add_argument("--algo", choices=list(algos), default=algo)
    p.add_argument("--preset", choices=["paper", "quick", "tiny"], default="quick")
    p.add_argument("--seed", type=int, default=0)


def reach_config(args: argparse.Namespace) -> RunConfig:
    """The reach run config that `add_run_arguments`' options name."""
    return build_config(
        preset_name=args.preset, env="reach", reward=args.reward, algo=args.algo, seed=args.seed
    )


def add_variant_argument(p: argparse.ArgumentParser) -> None:
    """The repeatable --variant NAME JSON option."""
    p.add_argument(
        "--variant",
        nargs=2,
        action="append",
        metavar=("NAME", "JSON"),
        help="agent overrides, e.g. base '{}' (repeatable)",
    )


def agent_variants(args: argparse.Namespace, base: RunConfig) -> list[tuple[str, AgentConfig]]:
    """Each --variant's overrides merged into `base.agent`; ("base", base.agent) when none."""
    variants = args.variant or [("base", "{}")]
    return [
        (name, AgentConfig.model_validate(deep_merge(base.agent.model_dump(), json.loads(js))))
        for name, js in variants
    ]
