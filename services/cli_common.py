"""Flags, logging and signal handling shared by the icac commands."""

from __future__ import annotations

import argparse
import logging
import signal
import threading
from pathlib import Path
from typing import Any

from icac.services.config import DEFAULT_RUN, ConfigError, RunConfig, build_config
from icac.services.transport import Endpoints

RUN_FLAGS = ("env", "reward", "algo", "preset", "seed")


def add_run_flags(parser: argparse.ArgumentParser, *, defaults: bool) -> None:
    """--env/--reward/--algo/--preset/--seed/--config/--run. Workers take no defaults (None =
    take the learner's value); the learner and icac-run start from the defaults shown."""
    d: dict[str, Any] = (
        {"env": "reach", "reward": "dense", "algo": "icac", "preset": "quick", "seed": 0}
        if defaults
        else dict.fromkeys(RUN_FLAGS)
    )
    g = parser.add_argument_group("run")
    g.add_argument(
        "--env",
        choices=["reach", "grasp", "dot"],
        default=d["env"],
        help="simulated task (default: %(default)s)",
    )
    g.add_argument(
        "--reward",
        choices=["dense", "sparse"],
        default=d["reward"],
        help="reward setting (default: %(default)s)",
    )
    g.add_argument(
        "--algo",
        choices=["icac", "cacla", "ddpg"],
        default=d["algo"],
        help="Deep ICAC, Deep CACLA or DDPG (default: %(default)s)",
    )
    g.add_argument(
        "--preset",
        choices=["paper", "quick", "tiny"],
        default=d["preset"],
        help="paper = Sec. 3.1 exactly; quick = the same algorithm sized for a CPU; "
        "tiny = for the Dot test env (default: %(default)s)",
    )
    g.add_argument("--seed", type=int, default=d["seed"], help="seed (default: %(default)s)")
    g.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="FILE",
        help="JSON file overriding any field of the run config (see docs/config.md)",
    )
    g.add_argument("--run", default=DEFAULT_RUN, help="run name: the Zenoh key prefix icac/<run>/")


def add_zenoh_flags(parser: argparse.ArgumentParser, *, listen_default: str | None) -> None:
    g = parser.add_argument_group("zenoh")
    g.add_argument(
        "--listen",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help="Zenoh locator to listen on, e.g. tcp/127.0.0.1:7447 (repeatable)"
        + (f"; default {listen_default} in peer mode" if listen_default else ""),
    )
    g.add_argument(
        "--connect",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help="Zenoh locator to connect to, e.g. tcp/10.0.0.5:7447 (repeatable)",
    )
    g.add_argument(
        "--mode",
        choices=["peer", "client"],
        default="peer",
        help="peer (default) or client of a Zenoh router (icac-router)",
    )
    g.add_argument(
        "--zenoh-config",
        type=Path,
        default=None,
        metavar="FILE",
        help="Zenoh JSON5 config (TLS, auth, ...; see deploy/)",
    )
    parser.set_defaults(_listen_default=listen_default)


def endpoints_from(args: argparse.Namespace) -> Endpoints:
    default = [args._listen_default] if args._listen_default and args.mode == "peer" else []
    listen = args.listen or default  # a client of a router listens nowhere by default
    return Endpoints(
        listen=tuple(listen),
        connect=tuple(args.connect or ()),
        mode=args.mode,
        config_file=args.zenoh_config,
    )


def config_from(args: argparse.Namespace, episodes: int | None) -> RunConfig:
    """The run's config from the run flags; a parser without --run (the analysis scripts) gets
    build_config's default run name."""
    return build_config(
        preset_name=args.preset,
        env=args.env,
        reward=args.reward,
        algo=args.algo,
        seed=args.seed,
        episodes=episodes,
        run=getattr(args, "run", DEFAULT_RUN),
        config_file=args.config,
    )


def check_worker_flags(args: argparse.Namespace, learner_cfg: RunConfig) -> None:
    """A worker given --env/--reward/--algo/--preset/--seed must agree with the learner's run."""
    have = {
        "env": learner_cfg.env.name,
        "reward": learner_cfg.env.reward,
        "algo": learner_cfg.agent.algo,
        "preset": learner_cfg.preset,
        "seed": learner_cfg.agent.seed,
    }
    wrong = [
        f"--{k} {getattr(args, k)} (learner: {have[k]})"
        for k in RUN_FLAGS
        if getattr(args, k) is not None and getattr(args, k) != have[k]
    ]
    if wrong:
        raise ConfigError(
            "this worker's flags disagree with the learner's run: "
            + ", ".join(wrong)
            + ". Drop them (a worker takes the learner's config) or start a matching learner."
        )


def add_threads_flag(parser: argparse.ArgumentParser, default: int | None) -> None:
    shown = "torch's default: one per core" if default is None else str(default)
    parser.add_argument(
        "--threads",
        type=int,
        default=default,
        metavar="N",
        help=f"torch CPU threads of this process (default: {shown})",
    )


def apply_threads(threads: int | None) -> None:
    """Set torch's intra-op threads (imports torch: call after argument errors are reported)."""
    if threads is None:
        return
    if threads < 1:
        raise ConfigError(f"--threads must be at least 1, got {threads}")
    import torch

    torch.set_num_threads(threads)


def setup_logging(verbose: bool, name: str) -> None:
    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.INFO,
        format=f"%(asctime)s {name} %(levelname)s %(message)s",
        datefmt="%H:%M:%S",
    )


class StopFlag:
    """Set by SIGINT or SIGTERM; long loops poll it and end cleanly."""

    def __init__(self) -> None:
        self._event = threading.Event()
        self.signal: int | None = None

    def install(self) -> StopFlag:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, _frame: object) -> None:
        self.signal = signum
        self._event.set()

    def __call__(self) -> bool:
        return self._event.is_set()

    def set(self) -> None:
        self._event.set()
