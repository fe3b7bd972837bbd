"""`--variant NAME JSON`: agent-config overrides that the analysis scripts run side by side."""

from __future__ import annotations

import argparse
import json

from icac.agent.config import AgentConfig
from icac.services.config import RunConfig, deep_merge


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
