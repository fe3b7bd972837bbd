"""``icac-robot-worker``: the NICO robot (or its twin) learning to grasp for a learner.

On any error, SIGINT or SIGTERM the robot is stopped safely (hold, open the hand, torque off)
and the process exits with a message saying so; unacked episodes stay in the SQLite outbox.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import socket
import sys
import time
from pathlib import Path

from icac.robot_worker.backends import BACKENDS
from icac.robot_worker.config import RobotConfig, load_robot_config
from icac.services.cli_common import (
    StopFlag,
    add_run_flags,
    add_zenoh_flags,
    check_worker_flags,
    endpoints_from,
    setup_logging,
)
from icac.services.config import ConfigError, RunConfig, env_spec

log = logging.getLogger("icac.robot_worker")
TASK = "grasp"  # Sec. 3.2.3: the real NICO learns the grasp task of Sec. 3.2.2


def default_outbox(run: str, worker_id: str) -> Path:
    state = Path(os.environ.get("XDG_STATE_HOME", Path.home() / ".local" / "state"))
    return state / "icac" / run / f"{worker_id}.outbox.sqlite"


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="icac-robot-worker",
        description="The NICO humanoid learning to grasp without human help (paper Sec. 3.2.3): "
        "runs the self-learning cycle on the real robot (nicomotion or dynamixel backend) or its "
        "MuJoCo twin (sim), acts with the learner's newest policy and streams its episodes to the "
        "learner over Zenoh, keeping each on disk until the learner acks it. See docs/robot.md.",
    )
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        help="how to drive the robot (required unless --print-config)",
    )
    p.add_argument(
        "--robot-config",
        type=Path,
        default=None,
        metavar="FILE",
        help="JSON robot config: servo ids and joint limits, camera, cycle, safety "
        "(see --print-config for every field and its default)",
    )
    p.add_argument(
        "--camera",
        default=None,
        metavar="SOURCE",
        help="camera device index, /dev/video path or video file (overrides camera.source; "
        "the sim backend renders its own)",
    )
    p.add_argument(
        "--outbox",
        type=Path,
        default=None,
        metavar="FILE",
        help="SQLite file of unacked episodes (default: $XDG_STATE_HOME/icac/<run>/<id>."
        "outbox.sqlite)",
    )
    p.add_argument(
        "--worker-id",
        default=f"robot-{socket.gethostname()}"[:64],
        help="unique id of this worker in the run, the same across restarts "
        "(default: robot-<hostname>)",
    )
    p.add_argument(
        "--episodes",
        type=int,
        default=None,
        help="stop after sending this many episodes (default: run until stopped)",
    )
    p.add_argument(
        "--print-config", action="store_true", help="print the default robot config and exit"
    )
    p.add_argument("-v", "--verbose", action="store_true")
    add_run_flags(p, defaults=False)
    add_zenoh_flags(p, listen_default=None)
    return p


def check_task(cfg: RunConfig) -> None:
    """The learner must run the grasp task (2 actions, episodes up to 50 steps), without
    action room."""
    if cfg.env.name != TASK:
        raise ConfigError(
            f"the robot learns the {TASK} task but the learner runs {cfg.env.name!r}: "
            f"start the learner with --env {TASK}"
        )
    if cfg.env.action_room != 0.0:
        raise ConfigError(
            f"env.action_room is {cfg.env.action_room} but the robot's actions are bounded "
            "shoulder steps (robot_worker/safety.py), not positions with room beyond the "
            "limits: start the learner with env.action_room 0"
        )


def robot_config(args: argparse.Namespace) -> RobotConfig:
    cfg = load_robot_config(args.robot_config)
    if args.camera is not None:
        cfg = cfg.model_copy(
            update={"camera": cfg.camera.model_copy(update={"source": args.camera})}
        )
    return cfg


def main(argv: list[str] | None = None) -> int:
    p = parser()
    args = p.parse_args(argv)
    if args.print_config:
        print(RobotConfig().model_dump_json(indent=2))
        return 0
    if args.backend is None:
        p.error("--backend is required")
    setup_logging(args.verbose, args.worker_id)
    stop = StopFlag().install()
    from icac.protocol.keys import validate_name

    try:
        validate_name(args.worker_id, "--worker-id")
        robot_cfg = robot_config(args)
    except ValueError as err:  # ConfigError is a ValueError
        print(f"icac-robot-worker: {err}", file=sys.stderr)
        return 2
    return _run(args, robot_cfg, stop)


def _run(args: argparse.Namespace, robot_cfg: RobotConfig, stop: StopFlag) -> int:
    import numpy as np

    from icac.agent.actor_core import ActorCore
    from icac.robot_worker.backends import build_robot
    from icac.robot_worker.config import HAND_SCALE_DEG
    from icac.robot_worker.cycle import CycleRunner
    from icac.robot_worker.interface import RobotError
    from icac.robot_worker.safety import SafeRobot, SafetyEnvelope, Watchdog, safe_stop
    from icac.robot_worker.worker import run_robot_worker
    from icac.services.outbox import SqliteOutbox
    from icac.services.transport import open_session
    from icac.services.worker_runtime import LearnerRefused, WorkerRuntime
    from icac.sim_workers.worker import worker_rng

    outbox = SqliteOutbox(args.outbox or default_outbox(args.run, args.worker_id))
    log.info("outbox %s holds %d unacked episodes", outbox.path, len(outbox))
    session = open_session(endpoints_from(args))
    runtime = WorkerRuntime(session, args.run, args.worker_id, "robot", outbox)
    robot: SafeRobot | None = None
    rc, why = 0, "done"
    try:
        cfg = runtime.join(stop)
        check_worker_flags(args, cfg)
        check_task(cfg)
        c, s = robot_cfg.cycle, robot_cfg.safety
        backend, place = build_robot(args.backend, robot_cfg, cfg.env.image_size, stop)
        robot = SafeRobot(
            backend, SafetyEnvelope.of(robot_cfg.shoulder, c.max_step_deg), s.max_speed_dps
        )
        robot.connect()
        scale = np.array([c.max_step_deg, HAND_SCALE_DEG])  # degrees of one action unit
        actor = ActorCore(cfg.agent, cfg.obs_shape, env_spec(TASK).action_dim, scale)
        runtime.attach(actor)
        now = time.monotonic()
        watchdog = Watchdog(s.policy_timeout_s, s.frame_timeout_s, now, now)
        runner = CycleRunner(
            robot, c, watchdog, place, worker_rng(cfg, args.worker_id, runtime.next_seq)
        )
        sent = run_robot_worker(runtime, runner, actor, stop, args.episodes)
        why = _signal_name(stop) or f"done after {sent} episodes"
    except InterruptedError:
        why = _signal_name(stop) or "stopped"
    except (ConfigError, LearnerRefused) as err:
        print(f"icac-robot-worker: {err}", file=sys.stderr)
        rc, why = 2, "configuration error"
    except RobotError as err:
        print(f"icac-robot-worker: robot error: {err}", file=sys.stderr)
        rc, why = 1, "robot error"
    except Exception as err:  # any failure: the robot must still be stopped safely
        log.exception("unexpected error")
        print(f"icac-robot-worker: error: {err!r}", file=sys.stderr)
        rc, why = 1, "error"
    finally:
        if robot is not None:
            failed = safe_stop(robot)
            if failed:
                print(
                    f"icac-robot-worker: SAFE STOP INCOMPLETE ({why}): "
                    + "; ".join(failed)
                    + ". Check the robot and cut its power if it still holds torque.",
                    file=sys.stderr,
                )
                rc = rc or 1
            else:
                print(
                    f"icac-robot-worker: robot stopped safely ({why}): hand open, torque released",
                    file=sys.stderr,
                )
        print(
            f"icac-robot-worker: {len(outbox)} unacked episodes kept in {outbox.path}",
            file=sys.stderr,
        )
        runtime.close()
        outbox.close()
        session.close()
    return rc


def _signal_name(stop: StopFlag) -> str | None:
    return signal.Signals(stop.signal).name if stop.signal is not None else None


if __name__ == "__main__":
    sys.exit(main())
