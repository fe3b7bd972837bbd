"""The whole robot worker (sim backend) with a real learner; its CLI's checks and messages.

The learner is killed mid-run (SIGKILL): the worker keeps its episodes on disk, its watchdog
holds the robot, SIGTERM stops it safely; a resumed learner and a restarted worker then get
every episode into the episode log exactly once, in an unbroken sequence.
"""

from __future__ import annotations

import json
import signal
import sqlite3
from pathlib import Path

import pytest
from conftest import metrics, wait_for

from icac.robot_worker import cli
from icac.robot_worker.config import RobotConfig, load_robot_config
from icac.services.config import ConfigError, EnvConfig, RunConfig
from icac.services.episode_log import EpisodeLog

LEARNER = "icac.services.learner_cli"
WORKER = "icac.robot_worker.cli"
MAX_STEPS = 5


def _outbox_seqs(path: Path) -> list[int]:
    if not path.exists():
        return []
    with sqlite3.connect(path) as db:
        return [row[0] for row in db.execute("SELECT seq FROM outbox ORDER BY seq")]


def test_robot_episodes_survive_a_learner_crash_and_a_worker_restart(tmp_path, endpoint, procs):
    run, outbox = tmp_path / "run", tmp_path / "nico.outbox.sqlite"
    learner_cfg = tmp_path / "learner.json"
    learner_cfg.write_text(
        json.dumps(  # free-running (not sync): episodes pile up in the outbox while it is down
            {"schedule": {"eval_every": 100000}, "transport": {"window": 64, "sync": False}}
        )
    )
    robot_cfg = tmp_path / "robot.json"
    robot_cfg.write_text(
        json.dumps(
            {
                "cycle": {"max_steps": MAX_STEPS, "hand_time_s": 0.1},
                "safety": {"policy_timeout_s": 3.0},
            }
        )
    )
    learner = ["--run-dir", str(run), "--listen", endpoint]
    procs.start("learner", LEARNER, *learner, "--env", "grasp", "--preset", "tiny",
                "--episodes", "1000", "--config", str(learner_cfg))  # fmt: skip
    worker = ["--backend", "sim", "--robot-config", str(robot_cfg), "--connect", endpoint,
              "--worker-id", "nico", "--outbox", str(outbox)]  # fmt: skip
    procs.start("robot", WORKER, *worker)

    wait_for(lambda: len(metrics(run, "episode")) >= 3, 120, "three robot episodes stored")
    first = metrics(run, "episode")
    assert {(e["worker"], e["source"]) for e in first} == {("nico", "robot")}
    assert all(1 <= e["steps"] <= MAX_STEPS for e in first)
    joined = [e for e in metrics(run, "event") if e["what"] == "worker_joined"]
    assert joined[0]["role"] == "robot"

    procs.signal("learner", signal.SIGKILL)
    procs.wait("learner", 10)
    wait_for(lambda: "holding position, no learner" in procs.log("robot"), 60, "the watchdog hold")
    kept = _outbox_seqs(outbox)
    assert kept, "episodes finished after the crash must wait in the outbox"
    procs.signal("robot", signal.SIGTERM)
    assert procs.wait("robot", 30) == 0, procs.log("robot")
    assert "robot stopped safely (SIGTERM): hand open, torque released" in procs.log("robot")
    assert _outbox_seqs(outbox) == kept  # nothing lost on the way out

    Path(endpoint.removeprefix("unixsock-stream/")).unlink(missing_ok=True)  # the dead listener's
    procs.start("learner2", LEARNER, *learner, "--resume")
    procs.start("robot2", WORKER, *worker, "--episodes", "2")
    assert procs.wait("robot2", 120) == 0, procs.log("robot2")
    assert _outbox_seqs(outbox) == []
    procs.signal("learner2", signal.SIGTERM)
    assert procs.wait("learner2", 30) == 0
    log = EpisodeLog(run)
    seqs = [record.episode.seq for record in log]
    kinds = {record.episode.worker_kind for record in log}
    log.close()
    assert kinds == {"robot"}
    assert sorted(seqs) == list(range(len(seqs)))  # every episode once, no gap
    assert set(kept) <= set(seqs) and len(seqs) >= max(kept) + 3  # the kept ones and 2 new


@pytest.fixture
def keep_signal_handlers():
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    yield
    for sig, handler in saved.items():
        signal.signal(sig, handler)


@pytest.mark.usefixtures("keep_signal_handlers")
def test_cli_refuses_bad_input_before_touching_anything(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main([])
    assert exit_.value.code == 2 and "--backend is required" in capsys.readouterr().err
    bad = tmp_path / "robot.json"
    bad.write_text(json.dumps({"cycle": {"speed_dps": 500.0}}))
    assert cli.main(["--backend", "sim", "--robot-config", str(bad)]) == 2
    assert "exceeds safety.max_speed_dps" in capsys.readouterr().err
    assert cli.main(["--backend", "sim", "--worker-id", "no/slash"]) == 2
    assert "--worker-id 'no/slash' is not a valid name" in capsys.readouterr().err


def test_print_config_round_trips(tmp_path, capsys):
    assert cli.main(["--print-config"]) == 0
    path = tmp_path / "nico.json"
    path.write_text(capsys.readouterr().out)
    assert load_robot_config(path) == RobotConfig()
    with pytest.raises(ConfigError, match="does not exist"):
        load_robot_config(tmp_path / "missing.json")


def test_the_robot_only_joins_a_grasp_run():
    cli.check_task(RunConfig(env=EnvConfig(name="grasp", image_size=(32, 64))))
    with pytest.raises(ConfigError, match="start the learner with --env grasp"):
        cli.check_task(RunConfig(env=EnvConfig(name="dot")))


def test_the_robot_refuses_a_run_with_action_room():
    with pytest.raises(ConfigError, match=r"start the learner with env\.action_room 0"):
        cli.check_task(RunConfig(env=EnvConfig(name="grasp", image_size=(32, 64), action_room=0.2)))
