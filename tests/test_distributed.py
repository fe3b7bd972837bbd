"""The distributed system with real processes and real Zenoh sessions on unix sockets (Dot env)."""

from __future__ import annotations

import json
import signal
import time
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import Procs, metrics, wait_for

from icac.agent.actor_core import ActorCore
from icac.agent.config import AgentConfig
from icac.agent.learner_core import LearnerCore
from icac.agent.loop import run_in_process
from icac.agent.presets import preset
from icac.services.config import RunConfig
from icac.services.episode_log import EpisodeLog
from icac.sim_workers.dot import DotEnv
from icac.sim_workers.worker import worker_rng

LEARNER = "icac.services.learner_cli"
WORKER = "icac.sim_workers.cli"
FAST_SCHEDULE = {
    "schedule": {
        "eval_every": 20,
        "eval_episodes": 5,
        "publish_every": 2,
        "checkpoint_every": 10,
        "metrics_every": 1,
    },
    "transport": {"resend_after_s": 1.0, "max_resend_after_s": 2.0},
}


def _config(tmp_path: Path, extra: dict | None = None) -> Path:
    path = tmp_path / "override.json"
    path.write_text(json.dumps({**FAST_SCHEDULE, **(extra or {})}))
    return path


def _start_learner(
    procs: Procs, name: str, run: Path, endpoint: str, episodes: int, config: Path, *extra: str
) -> None:
    procs.start(
        name,
        LEARNER,
        "--run-dir",
        str(run),
        "--listen",
        endpoint,
        "--env",
        "dot",
        "--preset",
        "tiny",
        "--episodes",
        str(episodes),
        "--config",
        str(config),
        "--threads",
        "1",  # tiny convs: a second thread only contends with the workers
        *extra,
    )


def _start_worker(procs: Procs, worker: str, endpoint: str) -> None:
    procs.start(worker, WORKER, "--connect", endpoint, "--worker-id", worker)


def _in_process(
    agent: AgentConfig, episodes: int, rng: np.random.Generator, **trials: int
) -> tuple[list[dict], LearnerCore]:
    """Dot through the in-process loop on one torch thread (as the learner's --threads 1 and a
    worker's default); its records and learner."""
    env = DotEnv()
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        learner = LearnerCore(agent, env.observation_space.shape, 2)
        actor = ActorCore(agent, env.observation_space.shape, 2, env.action_scale_deg)
        return run_in_process(env, learner, actor, episodes, rng, **trials), learner
    finally:
        torch.set_num_threads(threads)


def _logged(run: Path) -> list[tuple[str, int]]:
    log = EpisodeLog(run)
    try:
        return [(r.episode.worker_id, r.episode.seq) for r in log]
    finally:
        log.close()


def test_learner_and_two_workers_train_and_apply_new_policies(tmp_path, endpoint, procs):
    run = tmp_path / "run"
    free_running = {"transport": {**FAST_SCHEDULE["transport"], "sync": False}}
    _start_learner(procs, "learner", run, endpoint, 60, _config(tmp_path, free_running))
    for worker in ("w1", "w2"):
        _start_worker(procs, worker, endpoint)
    assert procs.wait("learner", 300) == 0, procs.log("learner")

    episodes = metrics(run, "episode")
    assert len(episodes) == 60
    by_worker = defaultdict(list)
    for rec in episodes:
        by_worker[rec["worker"]].append(rec)
    assert set(by_worker) == {"w1", "w2"}
    for worker, recs in by_worker.items():
        seqs = [r["seq"] for r in recs]
        assert len(set(seqs)) == len(seqs), f"{worker} has duplicate seqs"
        assert max(r["policy_version"] for r in recs) > 0, f"{worker} never applied a new policy"
        assert all(r["source"] == "sim" for r in recs)
    lags = [r["updates"] - r["policy_version"] for r in episodes]  # how stale the acting policy was
    assert min(lags) >= 0 and max(r["updates"] for r in episodes) > 0
    assert max(lags) > 0  # two workers, window 2, not a sync run: acting behind the learner
    assert [r["updates"] for r in episodes] == sorted(r["updates"] for r in episodes)
    updates = metrics(run, "update")
    assert updates and updates[-1]["updates"] > 0
    assert all(k in updates[-1] for k in ("replay_size", "updates"))
    evals = metrics(run, "eval")
    assert [e["episodes"] for e in evals] == [20, 40, 60]
    assert all(e["policy_version"] <= updates[-1]["updates"] for e in evals)
    joined = {e["worker"] for e in metrics(run, "event") if e["what"] == "worker_joined"}
    assert joined == {"w1", "w2"}
    assert sorted(_logged(run)) == sorted((r["worker"], r["seq"]) for r in episodes)
    config = json.loads((run / "config.json").read_text())
    assert config["env"]["name"] == "dot" and config["schedule"]["episodes"] == 60


def test_sync_run_acts_with_the_newest_policy_and_is_the_in_process_loop(tmp_path, endpoint, procs):
    """transport.sync with one worker is Algorithm 1's loop: no episode acted behind the
    learner, and the in-process loop given that worker's random stream and the run's config
    makes the same episodes, r_int and test trials, float for float."""
    run = tmp_path / "run"
    sync = {"transport": {**FAST_SCHEDULE["transport"], "sync": True, "window": 2}}
    _start_learner(procs, "learner", run, endpoint, 60, _config(tmp_path, sync))
    _start_worker(procs, "w1", endpoint)
    assert procs.wait("learner", 300) == 0, procs.log("learner")
    remote = metrics(run, "episode")
    assert len(remote) == 60 and [r["seq"] for r in remote] == list(range(60))
    trained = [r for r in remote if r["updates"] > 0]
    assert len(trained) > 20 and len({r["policy_version"] for r in trained}) > 20
    assert [r["updates"] - r["policy_version"] for r in trained] == [0] * len(trained)
    assert len(metrics(run, "eval")) == 3  # test trials still run between the episodes
    cfg = RunConfig.model_validate_json((run / "config.json").read_text())
    records, _ = _in_process(
        cfg.agent,
        60,
        worker_rng(cfg, "w1"),
        eval_every=cfg.schedule.eval_every,
        eval_episodes=cfg.schedule.eval_episodes,
    )
    local = [r for r in records if r["kind"] == "episode"]
    for key, local_key in (
        ("return_ext", "return_ext"),
        ("return_int", "return_int"),
        ("steps", "length"),
    ):
        assert [r[key] for r in remote] == [r[local_key] for r in local], key
    local_tests = [r["returns"] for r in records if r["kind"] == "eval"]
    assert [e["returns"] for e in metrics(run, "eval")] == local_tests


def test_worker_started_before_the_learner_waits_then_joins(tmp_path, endpoint, procs):
    run = tmp_path / "run"
    _start_worker(procs, "early", endpoint)
    wait_for(lambda: "waiting for a learner" in procs.log("early"), 60, "the waiting log line")
    time.sleep(1.0)
    assert procs.procs["early"].poll() is None
    _start_learner(procs, "learner", run, endpoint, 10, _config(tmp_path))
    assert procs.wait("learner", 240) == 0, procs.log("learner")
    assert {r["worker"] for r in metrics(run, "episode")} == {"early"}
    assert "joined run" in procs.log("early")


def test_sigkill_learner_and_resume_loses_and_duplicates_nothing(tmp_path, endpoint, procs):
    run = tmp_path / "run"
    config = _config(tmp_path)
    _start_learner(procs, "learner", run, endpoint, 70, config)
    for worker in ("w1", "w2"):
        _start_worker(procs, worker, endpoint)
    wait_for(lambda: len(metrics(run, "episode")) >= 25, 240, "25 stored episodes")
    procs.signal("learner", signal.SIGKILL)
    procs.wait("learner", 30)
    acked_before = {(r["worker"], r["seq"]) for r in metrics(run, "episode")}
    time.sleep(2.0)  # workers keep running, resending into the void
    _start_learner(procs, "learner2", run, endpoint, 70, config, "--resume")
    assert procs.wait("learner2", 300) == 0, procs.log("learner2")

    logged = _logged(run)
    counts = Counter(logged)
    assert all(n == 1 for n in counts.values()), "an episode was stored twice"
    assert acked_before <= set(counts), "an episode acked before the crash is missing"
    for worker in ("w1", "w2"):
        seqs = sorted(s for w, s in logged if w == worker)
        assert seqs == list(range(len(seqs))), f"{worker}'s seqs have a gap: {seqs}"
    assert len(logged) == 70
    resumed = [e for e in metrics(run, "event") if e["what"] == "resumed"]
    assert resumed and resumed[0]["episodes"] >= 25 and resumed[0]["from_checkpoint"]
    starts = [json.loads(line) for line in (run / "environment.jsonl").read_text().splitlines()]
    assert [s["role"] for s in starts] == ["learner", "learner"]  # one line per start
    assert "--resume" not in starts[0]["argv"] and "--resume" in starts[1]["argv"]


@pytest.mark.timeout(900)
def test_distributed_run_trains_like_the_in_process_loop(tmp_path, endpoint, procs):
    """Same seed and tiny Dot setup, in-process reference vs learner + 1 worker: the same
    update-to-data ratio, the same test-trial schedule, and a CAE trained by the workers' stream.

    Whether a 400-episode Dot run takes off depends on the seed, the CPU's rounding and (for a
    distributed run) timing, which makes another stream of experience: φ's ReLU units die in
    the first updates and how many survive decides it (docs/results.md). Returns of one run of
    each therefore differ by more than any fixed bound (3.2 apart in one CI run), so they are
    printed, not compared; tests/test_learning_dot.py requires learning, over two seeds.
    """
    episodes, every = 400, 100
    records, learner = _in_process(
        preset("tiny", "dot"), episodes, np.random.default_rng(0), eval_every=every
    )
    local_evals = [r["mean_return"] for r in records if r["kind"] == "eval"]
    local_eps = [r for r in records if r["kind"] == "episode"]
    local_ratio = learner.updates / sum(r["length"] for r in local_eps)

    run = tmp_path / "run"
    trials = {"schedule": {"eval_every": every, "eval_episodes": 20}}
    _start_learner(procs, "learner", run, endpoint, episodes, _config(tmp_path, trials))
    _start_worker(procs, "w1", endpoint)
    assert procs.wait("learner", 800) == 0, procs.log("learner")
    remote_evals = [e["mean_return"] for e in metrics(run, "eval")]
    remote_eps = metrics(run, "episode")
    finished = [e for e in metrics(run, "event") if e["what"] == "finished"]
    remote_ratio = finished[0]["updates"] / sum(r["steps"] for r in remote_eps)

    assert len(local_evals) == len(remote_evals) == episodes // every
    assert abs(remote_ratio - local_ratio) < 0.05 * local_ratio, (local_ratio, remote_ratio)
    # The CAE learns past the mean image it starts at (cae.output_bias "data_mean"). In process
    # (Dot, seeds 0–3) L_c ended at 0.57–0.89 of its start; with PyTorch's init, where φ learned
    # nothing past the mean image, at 0.998–1.0.
    loss_c = [u["loss_c"] for u in metrics(run, "update")]  # every 10th update, from the 10th
    assert np.mean(loss_c[-10:]) < 0.95 * np.mean(loss_c[:3]), loss_c
    local_train = np.mean([r["return_ext"] for r in local_eps[-100:]])
    remote_train = np.mean([r["return_ext"] for r in remote_eps[-100:]])
    print(f"last 100 training returns: local {local_train:.2f}, distributed {remote_train:.2f}")
    print(f"test trials: in process {local_evals}, distributed {remote_evals}")
