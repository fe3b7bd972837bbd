"""Multi-host through icac-router: router, learner and two workers on their own network
namespaces (deploy/netns.sh); a worker's cable is pulled for 20 s and plugged back."""

from __future__ import annotations

import json
import subprocess
import time
import uuid
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import pytest
from conftest import Procs, metrics, wait_for

from icac.services.episode_log import EpisodeLog

NETNS = Path(__file__).resolve().parents[1] / "deploy" / "netns.sh"
ROUTER_URL = "tcp/10.213.0.1:7447"
PER_WORKER = 30
LIGHT = {
    "schedule": {"eval_every": 100_000, "publish_every": 2, "metrics_every": 1},
    "transport": {"resend_after_s": 1.0, "max_resend_after_s": 2.0},
    "agent": {"rate": {"min_size": 16, "updates_per_transition": 0.2, "updates_per_episode": 0.0}},
}


def _netns(*args: str) -> None:
    subprocess.run([str(NETNS), *args], check=True, capture_output=True)


@pytest.fixture
def hosts() -> Iterator[str]:
    """A fresh topology; always removed, also when the test fails."""
    prefix = f"icac{uuid.uuid4().hex[:6]}"
    try:
        _netns("up", prefix)
        yield prefix
    finally:
        _netns("down", prefix)


def _on(prefix: str, host: str) -> tuple[str, ...]:
    return ("ip", "netns", "exec", f"{prefix}-{host}")


def _logged(run: Path) -> list[tuple[str, int]]:
    log = EpisodeLog(run)
    try:
        return [(r.episode.worker_id, r.episode.seq) for r in log]
    finally:
        log.close()


def _events(run: Path, what: str, worker: str) -> list[dict]:
    return [e for e in metrics(run, "event") if e["what"] == what and e.get("worker") == worker]


def test_learning_across_hosts_survives_a_20s_link_cut(tmp_path: Path, hosts: str, procs: Procs):
    config = tmp_path / "override.json"
    config.write_text(json.dumps(LIGHT))
    run = tmp_path / "run"
    client = ("--mode", "client", "--connect", ROUTER_URL)
    procs.start(
        "router", "icac.services.router", "--listen", ROUTER_URL, prefix=_on(hosts, "router")
    )
    procs.start(
        "learner", "icac.services.learner_cli", "--run-dir", str(run), "--env", "dot",
        "--preset", "tiny", "--episodes", str(2 * PER_WORKER), "--config", str(config), *client,
        prefix=_on(hosts, "learner"),
    )  # fmt: skip
    for worker in ("worker1", "worker2"):
        procs.start(
            worker, "icac.sim_workers.cli", "--worker-id", worker, "--episodes", str(PER_WORKER),
            *client, prefix=_on(hosts, worker),
        )  # fmt: skip

    def stored(worker: str) -> int:
        return sum(1 for r in metrics(run, "episode") if r["worker"] == worker)

    wait_for(lambda: stored("worker1") >= 5, 120, "5 episodes of worker1 across the hosts")
    _netns("cut", hosts, "worker1")
    cut_at = time.time()
    try:
        wait_for(
            lambda: _events(run, "worker_left", "worker1"), 19, "the learner to see worker1 go"
        )
        during = stored("worker1")
        time.sleep(max(0.0, 20.0 - (time.time() - cut_at)))
        assert stored("worker1") == during, "worker1 got through a cut cable"
    finally:
        _netns("restore", hosts, "worker1")
    assert procs.wait("learner", 180) == 0, procs.log("learner")
    for worker in ("worker1", "worker2"):
        assert procs.wait(worker, 60) == 0, procs.log(worker)

    logged = _logged(run)
    counts = Counter(logged)
    assert all(n == 1 for n in counts.values()), "an episode was stored twice"
    for worker in ("worker1", "worker2"):
        seqs = sorted(s for w, s in logged if w == worker)
        assert seqs == list(range(PER_WORKER)), f"{worker} lost episodes: {seqs}"
    left = _events(run, "worker_left", "worker1")[0]
    back = [e for e in _events(run, "worker_joined", "worker1") if e["time"] > left["time"]]
    assert back, "worker1 never rejoined after the cable came back"
    assert "learner is back: resending" in procs.log("worker1")
    assert "worker worker1 (sim) left" in procs.log("learner")
    assert "link down" in procs.log("router") and "link up" in procs.log("router")
