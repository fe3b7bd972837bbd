"""Faults in the router topology (learner and workers are clients of icac-router, loopback):
SIGKILL of a worker, of the router, and of the learner followed by ``--resume``; and a learner
too busy to answer a worker's hello in time."""

from __future__ import annotations

import json
import signal
import time
from collections import Counter
from pathlib import Path

import pytest
import zenoh
from conftest import Procs, metrics, wait_for

from icac.protocol.codec import encode
from icac.protocol.keys import Keys
from icac.protocol.messages import WelcomeMsg
from icac.services.config import build_config
from icac.services.episode_log import EpisodeLog
from icac.services.outbox import MemoryOutbox
from icac.services.worker_runtime import LearnerRefused, WorkerRuntime

ROUTER = "icac.services.router"
LEARNER = "icac.services.learner_cli"
WORKER = "icac.sim_workers.cli"
LIGHT = {
    "schedule": {"eval_every": 100_000, "publish_every": 2, "metrics_every": 1,
                 "checkpoint_every": 10},
    "transport": {"resend_after_s": 1.0, "max_resend_after_s": 2.0},
    "agent": {"rate": {"min_size": 16, "updates_per_transition": 0.2, "updates_per_episode": 0.0}},
}  # fmt: skip


class Topology:
    """icac-router on ``url``; a learner and workers as its clients, in ``procs``."""

    def __init__(self, tmp_path: Path, procs: Procs, url: str) -> None:
        self.procs = procs
        self.url = url
        self.run = tmp_path / "run"
        self.config = tmp_path / "override.json"
        self.config.write_text(json.dumps(LIGHT))

    def router(self, name: str = "router") -> None:
        self.procs.start(name, ROUTER, "--listen", self.url)
        wait_for(lambda: "router up" in self.procs.log(name), 30, f"{name} to start")

    def learner(self, name: str, episodes: int, *extra: str) -> None:
        self.procs.start(
            name, LEARNER, "--run-dir", str(self.run), "--env", "dot", "--preset", "tiny",
            "--episodes", str(episodes), "--config", str(self.config),
            # a client listens nowhere useful; keep it off the default tcp/127.0.0.1:7447
            "--listen", f"{self.url}-{name}", "--mode", "client", "--connect", self.url, *extra,
        )  # fmt: skip

    def worker(self, name: str) -> None:
        self.procs.start(
            name, WORKER, "--worker-id", name, "--mode", "client", "--connect", self.url
        )

    def stored(self, worker: str | None = None) -> int:
        return sum(1 for r in metrics(self.run, "episode") if worker in (None, r["worker"]))

    def logged(self) -> list[tuple[str, int]]:
        log = EpisodeLog(self.run)
        try:
            return [(r.episode.worker_id, r.episode.seq) for r in log]
        finally:
            log.close()

    def assert_once_without_gaps(self, workers: tuple[str, ...]) -> list[tuple[str, int]]:
        logged = self.logged()
        assert all(n == 1 for n in Counter(logged).values()), "an episode was stored twice"
        for worker in workers:
            seqs = sorted(s for w, s in logged if w == worker)
            assert seqs == list(range(len(seqs))), f"{worker}'s seqs have a gap: {seqs}"
        return logged


def test_sigkill_of_a_worker_the_others_continue(tmp_path, endpoint, procs):
    top = Topology(tmp_path, procs, endpoint)
    top.router()
    top.learner("learner", 50)
    for worker in ("w1", "w2"):
        top.worker(worker)
    wait_for(lambda: top.stored("w1") >= 5, 120, "5 episodes of w1")
    procs.signal("w1", signal.SIGKILL)
    procs.wait("w1", 10)
    killed_at = time.time()
    assert procs.wait("learner", 180) == 0, procs.log("learner")

    left = [e for e in metrics(top.run, "event") if e["what"] == "worker_left"]
    assert [e["worker"] for e in left][:1] == ["w1"], "the learner did not log w1's departure"
    assert left[0]["time"] - killed_at < 5, "the departure was noticed late"
    assert "worker w1 (sim) left" in procs.log("learner")
    # (w1's episodes received before the kill may still be stored after its departure)
    after = [r for r in metrics(top.run, "episode") if r["time"] > left[0]["time"]]
    assert [r for r in after if r["worker"] == "w2"], "w2 did not carry on alone"
    top.assert_once_without_gaps(("w1", "w2"))
    assert top.stored() == 50


def test_sigkill_of_the_router_everyone_reconnects(tmp_path, endpoint, procs):
    top = Topology(tmp_path, procs, endpoint)
    top.router()
    top.learner("learner", 50)
    for worker in ("w1", "w2"):
        top.worker(worker)
    wait_for(lambda: top.stored("w1") >= 5 and top.stored("w2") >= 5, 120, "episodes of both")
    procs.signal("router", signal.SIGKILL)
    procs.wait("router", 10)
    time.sleep(3.0)  # everyone notices (the links close) and keeps retrying
    restarted_at = time.time()
    top.router("router2")
    assert procs.wait("learner", 180) == 0, procs.log("learner")

    after = [r for r in metrics(top.run, "episode") if r["time"] > restarted_at]
    assert {r["worker"] for r in after} == {"w1", "w2"}, "not every worker came back"
    assert max(r["policy_version"] for r in after) > 0
    top.assert_once_without_gaps(("w1", "w2"))
    assert top.stored() == 50
    for worker in ("w1", "w2"):
        assert "learner is back" in procs.log(worker)


def test_sigkill_of_the_learner_and_resume_through_the_router(tmp_path, endpoint, procs):
    top = Topology(tmp_path, procs, endpoint)
    top.router()
    top.learner("learner", 60)
    for worker in ("w1", "w2"):
        top.worker(worker)
    wait_for(lambda: top.stored() >= 20, 120, "20 stored episodes")
    procs.signal("learner", signal.SIGKILL)
    procs.wait("learner", 10)
    acked_before = {(r["worker"], r["seq"]) for r in metrics(top.run, "episode")}
    time.sleep(2.0)  # the workers keep running and resending into the void
    top.learner("learner2", 60, "--resume")
    assert procs.wait("learner2", 180) == 0, procs.log("learner2")

    logged = top.assert_once_without_gaps(("w1", "w2"))
    assert acked_before <= set(logged), "an episode stored before the crash is missing"
    assert len(logged) == 60
    assert {w for w, _ in logged[len(acked_before) :]} == {"w1", "w2"}, "a worker did not resend"
    for worker in ("w1", "w2"):
        assert "learner is back" in procs.log(worker)


def test_a_learner_too_busy_to_answer_a_hello_in_time_is_asked_again(endpoint, session_factory):
    """Zenoh answers a query that outlives its timeout with its own "Timeout" error: that is not
    a refusal, the worker must keep asking (it gave up with LearnerRefused before)."""
    cfg = build_config(preset_name="tiny", env="dot", reward="dense", algo="icac", seed=0)
    learner = session_factory(listen=(endpoint,))
    keys = Keys(cfg.run)
    asked: list[zenoh.Query] = []  # the first query is held unanswered past its timeout

    def answer_the_second(query: zenoh.Query) -> None:
        if not asked:
            asked.append(query)
            return
        welcome = WelcomeMsg(run=cfg.run, next_seq=3, policy_version=0, config_json=cfg.to_json())
        query.reply(keys.hello, encode(welcome))
        asked.append(query.key_expr)

    queryable = learner.declare_queryable(keys.hello, answer_the_second)
    worker = session_factory(connect=(endpoint,))
    runtime = WorkerRuntime(worker, cfg.run, "w1", "sim", MemoryOutbox(), join_timeout_s=0.5)
    try:
        joined = runtime.join(lambda: False)
    finally:
        runtime.close()
        queryable.undeclare()
    assert len(asked) == 2 and joined.run == cfg.run and runtime._seq == 3


def test_a_learner_that_refuses_a_hello_still_stops_the_worker(endpoint, session_factory):
    learner = session_factory(listen=(endpoint,))
    queryable = learner.declare_queryable(
        Keys("icac").hello, lambda query: query.reply_err(b"rejected: architecture mismatch")
    )
    worker = session_factory(connect=(endpoint,))
    runtime = WorkerRuntime(worker, "icac", "w1", "sim", MemoryOutbox(), join_timeout_s=2.0)
    try:
        with pytest.raises(LearnerRefused, match="architecture mismatch"):
            runtime.join(lambda: False)
    finally:
        runtime.close()
        queryable.undeclare()
