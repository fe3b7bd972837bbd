"""``icac-learner``: the central learner process of one run."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from icac.services import environment, run_lock
from icac.services.cli_common import (
    StopFlag,
    add_run_flags,
    add_threads_flag,
    add_zenoh_flags,
    apply_threads,
    config_from,
    endpoints_from,
    setup_logging,
)
from icac.services.config import ConfigError, RunConfig, load_run_config
from icac.services.recording_setup import (
    RerunTarget,
    add_learner_rerun_flags,
    learner_rerun,
    recorder_options,
)
from icac.services.transport import open_session

log = logging.getLogger("icac.learner")


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="icac-learner",
        description="Run the Deep ICAC / Deep CACLA / DDPG learner: receives episodes from workers "
        "over Zenoh, trains, publishes policies and schedules test trials. Writes config.json, "
        "environment.jsonl (the machine and libraries, a line per start), metrics.jsonl, "
        "episodes.log and checkpoints/ into --run-dir.",
    )
    p.add_argument("--run-dir", type=Path, required=True, help="directory of this run")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --run-dir from its checkpoint and episode log",
    )
    p.add_argument(
        "--episodes",
        type=int,
        default=None,
        help="training episodes before the learner stops (default: the config's, 10000)",
    )
    p.add_argument("-v", "--verbose", action="store_true")
    add_threads_flag(p, default=None)
    add_run_flags(p, defaults=True)
    add_zenoh_flags(p, listen_default="tcp/127.0.0.1:7447")
    add_learner_rerun_flags(p)
    return p


def resolve(args: argparse.Namespace) -> RunConfig:
    """The run's config: config.json of the run directory when resuming, else from the flags."""
    path = args.run_dir / "config.json"
    if args.resume:
        cfg = load_run_config(args.run_dir)
        if args.episodes is not None:
            cfg.schedule.episodes = args.episodes
        return cfg
    if path.exists():
        raise ConfigError(
            f"{args.run_dir} already holds a run (config.json); pass --resume to continue it "
            "or choose another --run-dir"
        )
    return config_from(args, args.episodes)


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    setup_logging(args.verbose, "learner")
    try:
        cfg = resolve(args)
        apply_threads(args.threads)
        rerun_target, recording_id = learner_rerun(args, args.run_dir)
    except ConfigError as err:
        print(f"icac-learner: {err}", file=sys.stderr)
        return 2
    try:
        with run_lock.hold(args.run_dir):
            return serve(args, cfg, rerun_target, recording_id)
    except run_lock.RunDirInUse as err:
        print(f"icac-learner: {err}", file=sys.stderr)
        return 2


def serve(
    args: argparse.Namespace, cfg: RunConfig, rerun_target: RerunTarget, recording_id: str
) -> int:
    """Write config.json and environment.jsonl's line, then run the learner service until its
    budget is done or a signal."""
    (args.run_dir / "config.json").write_text(cfg.to_json())
    environment.append(args.run_dir, "learner")
    stop = StopFlag().install()
    from icac.services.learner import LearnerService  # torch import after argument errors
    from icac.services.recorder import Recorder

    recorder = None
    if rerun_target.enabled:
        recorder = Recorder.open(rerun_target, recording_id, recorder_options(args))
        log.info("rerun: %s, recording id %s", rerun_target.describe(), recording_id)
    endpoints = endpoints_from(args)
    session = open_session(endpoints)
    try:
        observers = [recorder] if recorder is not None else []
        service = LearnerService(
            cfg, args.run_dir, session, resume=args.resume, observers=observers
        )
        log.info(
            "learner up: run %r, %s %s %s, listening on %s, budget %d episodes",
            cfg.run,
            cfg.agent.algo,
            cfg.env.name,
            cfg.env.reward,
            ", ".join(endpoints.listen) or "-",
            cfg.schedule.episodes,
        )
        try:
            service.run(stop)
        finally:
            service.close()
    finally:
        session.close()
        if recorder is not None:
            recorder.close()
    log.info("learner stopped (%s)", "signal" if stop() else "episode budget done")
    return 0


if __name__ == "__main__":
    sys.exit(main())
