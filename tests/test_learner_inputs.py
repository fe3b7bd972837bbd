"""A running learner (a thread, real Zenoh) and a hand-driven worker: duplicates, bad input."""

from __future__ import annotations

import shutil
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import msgpack
import numpy as np
import pytest
import zenoh
from conftest import metrics, wait_for

from icac.protocol.arrays import Array
from icac.protocol.codec import decode, encode
from icac.protocol.keys import Keys
from icac.protocol.messages import AckMsg, EpisodeMsg, HelloMsg, PolicyMsg, WelcomeMsg
from icac.services.config import RunConfig, build_config
from icac.services.learner import LearnerService
from icac.services.transport import RELIABLE, Endpoints, open_session

CONFIG = build_config(preset_name="tiny", env="dot", reward="dense", algo="icac", seed=0)
OBS = CONFIG.obs_shape


@contextmanager
def running_learner(
    cfg: RunConfig, run_dir: Path, endpoint: str, resume: bool = False
) -> Iterator[LearnerService]:
    """A LearnerService looping in a thread on its own listening session; stopped and closed."""
    session = open_session(Endpoints(listen=(endpoint,)))
    service = LearnerService(cfg, run_dir, session, resume=resume)
    stop = threading.Event()
    thread = threading.Thread(target=service.run, args=(stop.is_set,), daemon=True)
    thread.start()
    try:
        yield service
    finally:
        stop.set()
        thread.join(60)
        service.close()
        session.close()


@pytest.fixture
def learner(tmp_path: Path, endpoint: str) -> Iterator[LearnerService]:
    with running_learner(CONFIG, tmp_path / "run", endpoint) as service:
        yield service


@pytest.fixture
def worker(endpoint: str, session_factory) -> zenoh.Session:
    return session_factory(connect=(endpoint,))


def _episode(seq: int, worker_id: str = "w9", steps: int = 3, **overrides) -> EpisodeMsg:
    rng = np.random.default_rng(seq)
    fields = {
        "worker_id": worker_id,
        "worker_kind": "sim",
        "seq": seq,
        "policy_version": 0,
        "obs": Array.from_numpy(rng.integers(0, 255, (steps + 1, *OBS), dtype=np.uint8)),
        "actions": Array.from_numpy(rng.uniform(-1, 1, (steps, 2)).astype(np.float32)),
        "rewards": Array.from_numpy(rng.normal(size=steps).astype(np.float32)),
        "terminated": False,
        "truncated": True,
        "success": False,
        "env_steps_per_s": 10.0,
    }
    return EpisodeMsg(**{**fields, **overrides})


class _Acks:
    def __init__(self, session: zenoh.Session, keys: Keys, worker_id: str = "w9") -> None:
        self.got: list[AckMsg] = []
        self.sub = session.declare_subscriber(
            keys.ack(worker_id), lambda s: self.got.append(decode(s.payload.to_bytes(), AckMsg))
        )

    def wait(self, n: int) -> list[AckMsg]:
        wait_for(lambda: len(self.got) >= n, 30, f"{n} acks")
        return self.got


def _hello(session: zenoh.Session, keys: Keys) -> WelcomeMsg:
    def ask():
        hello = encode(HelloMsg(worker_id="w9", worker_kind="sim"))
        for reply in session.get(keys.hello, payload=hello, timeout=2.0):
            if reply.ok is not None:
                return decode(reply.ok.payload.to_bytes(), WelcomeMsg)
        return None

    return wait_for(ask, 30, "the learner's welcome")


def test_a_duplicate_episode_is_acked_but_stored_once(learner, worker):
    keys = Keys("icac")
    welcome = _hello(worker, keys)
    assert welcome.next_seq == 0 and welcome.run == "icac"
    acks = _Acks(worker, keys)
    at_bound = np.array([[1.0, 0.0], [0.0, -1.0], [0.5, 0.5]], np.float32)  # 2 of 6 at ±1
    payload = encode(_episode(0, actions=Array.from_numpy(at_bound)))
    worker.put(keys.episode("w9"), payload)
    acks.wait(1)
    worker.put(keys.episode("w9"), payload)
    got = acks.wait(2)
    assert [(a.seq, a.status) for a in got] == [(0, "stored"), (0, "duplicate")]
    (line,) = metrics(learner.run_dir, "episode")
    assert line["action_at_bound"] == pytest.approx(2 / 6)
    assert line["joints_at_bound"] == pytest.approx([1 / 3, 1 / 3])
    assert line["updates"] == 0 and line["policy_version"] == 0  # no update yet: no lag
    assert line["itm_nodes"] == learner.core.intrinsic.num_nodes >= 1  # the map after scoring
    assert learner.stored_episodes == 1
    assert _hello(worker, keys).next_seq == 1  # a restarted worker continues after seq 0


def test_an_agent_without_a_map_writes_no_map_size(tmp_path, endpoint, worker):
    """Deep CACLA's episode line holds no itm_nodes, as the in-process loop's (not a 0)."""
    cfg = build_config(preset_name="tiny", env="dot", reward="dense", algo="cacla", seed=0)
    keys = Keys("icac")
    with running_learner(cfg, tmp_path / "run", endpoint) as service:
        _hello(worker, keys)
        acks = _Acks(worker, keys)
        worker.put(keys.episode("w9"), encode(_episode(0)))
        acks.wait(1)
        (line,) = metrics(service.run_dir, "episode")
    assert service.core.intrinsic is None
    assert "itm_nodes" not in line and line["return_int"] == 0.0


def test_bad_payloads_on_every_key_are_rejected_while_valid_episodes_flow(learner, worker):
    keys = Keys("icac")
    _hello(worker, keys)
    acks = _Acks(worker, keys)
    nan_rewards = Array.from_numpy(np.array([np.nan, 0, 0], dtype=np.float32))
    wrong_obs = Array.from_numpy(np.zeros((4, 5, 5, 3), dtype=np.uint8))
    good = encode(_episode(1))
    raw = msgpack.unpackb(good, raw=False)
    bad_episodes = {
        "not_msgpack": b"\xc1garbage",
        "schema_version": msgpack.packb({**raw, "schema_version": 99}),
        "wrong_shape": encode(_episode(2, obs=wrong_obs)),
        "non_finite": encode(_episode(3, rewards=nan_rewards)),
        "oversize": b"\x00" * (EpisodeMsg.max_bytes + 1),
        "unknown_worker_kind": msgpack.packb({**raw, "worker_kind": "drone"}),
        "bad_key": encode(_episode(4, worker_id="w8")),  # w8's episode on w9's key
    }
    for seq, payload in enumerate(bad_episodes.values()):
        worker.put(keys.episode("w9"), payload, **RELIABLE)
        worker.put(
            keys.episode("w9"), encode(_episode(100 + seq)), **RELIABLE
        )  # a valid one in between
    for key in (keys.eval_result("w9"), keys.stats("w9")):
        worker.put(key, b"\x93\x01\x02")
    for reply in worker.get(keys.hello, payload=b"\xff\xfe", timeout=5.0):
        assert reply.err is not None  # a hello that is not a HelloMsg gets an error reply
    for reply in worker.get(f"{keys.policy}?version=abc", timeout=5.0):
        assert reply.err is not None
    token = worker.liveliness().declare_token(f"{keys.prefix}/alive/intruder/x")

    got = acks.wait(len(bad_episodes))
    assert sorted(a.seq for a in got) == [100 + i for i in range(len(bad_episodes))]
    assert all(a.status == "stored" for a in got)
    expected = set(bad_episodes)
    wait_for(lambda: expected <= set(learner.rejects.counts), 30, "every reject reason counted")
    events = {e["reason"] for e in metrics(learner.run_dir, "event") if e["what"] == "rejected"}
    assert expected <= events
    token.undeclare()
    # still healthy: a further valid episode is stored and acked
    worker.put(keys.episode("w9"), encode(_episode(200)))
    wait_for(lambda: any(a.seq == 200 for a in acks.got), 30, "the ack after the flood")
    assert learner.stored_episodes == len(bad_episodes) + 1


def test_an_episode_the_learner_cannot_store_yet_is_held_then_stored(tmp_path, endpoint, worker):
    cfg = CONFIG.model_copy(deep=True)
    cfg.agent.rate.min_size = 1
    cfg.agent.rate.updates_per_transition = 20.0  # 60 updates owed after a 3-step episode
    cfg.agent.rate.max_owed_updates = 1.0
    cfg.transport.sync = False  # free-running: seq 0 is acked before its updates are done
    with running_learner(cfg, tmp_path / "run", endpoint) as service:
        keys = Keys("icac")
        _hello(worker, keys)
        acks = _Acks(worker, keys)
        worker.put(keys.episode("w9"), encode(_episode(0)), **RELIABLE)
        acks.wait(1)
        worker.put(keys.episode("w9"), encode(_episode(1)), **RELIABLE)
        wait_for(lambda: any(a.seq == 1 and a.status == "stored" for a in acks.got), 120, "seq 1")
        statuses = [a.status for a in acks.got if a.seq == 1]
        assert statuses[0] == "held" and statuses[-1] == "stored"
        assert service.core.updates >= 60  # it trained what it owed before storing seq 1


def test_a_sync_run_acks_an_episode_after_its_updates_naming_their_policy(
    tmp_path, endpoint, worker
):
    cfg = CONFIG.model_copy(deep=True)
    cfg.agent.rate.min_size = 1
    cfg.agent.rate.updates_per_transition = 20.0  # 60 updates owed after a 3-step episode
    assert cfg.transport.sync  # the default
    with running_learner(cfg, tmp_path / "run", endpoint) as service:
        keys = Keys("icac")
        _hello(worker, keys)
        acks = _Acks(worker, keys)
        worker.put(keys.episode("w9"), encode(_episode(0)), **RELIABLE)
        (ack,) = acks.wait(1)
        assert ack.status == "stored" and ack.policy_version == service.core.updates >= 60


def test_start_steps_episodes_are_marked_by_their_policy_version_live_and_on_resume(
    tmp_path, endpoint, worker
):
    cfg = CONFIG.model_copy(deep=True)
    cfg.agent.exploration.uniform_updates = 5
    cfg.agent.rate.min_size = 1000  # no training: the replay holds what arrived, unsampled
    run_dir = tmp_path / "run"

    def marked(service: LearnerService) -> np.ndarray:
        batch = service.core.replay.sample(64, beta=1.0, rng=np.random.default_rng(0))
        return np.stack([batch.indices, batch.uniform])

    with running_learner(cfg, run_dir, endpoint) as service:
        keys = Keys("icac")
        _hello(worker, keys)
        acks = _Acks(worker, keys)
        worker.put(keys.episode("w9"), encode(_episode(0, policy_version=4)), **RELIABLE)
        acks.wait(1)  # slots 0-2: a start steps' episode; slots 4-6: the Gaussian's
        worker.put(keys.episode("w9"), encode(_episode(1, policy_version=5)), **RELIABLE)
        acks.wait(2)
        live = marked(service)
    np.testing.assert_array_equal(live[1], live[0] < 3)
    assert live[1].any() and not live[1].all()
    with running_learner(cfg, run_dir, endpoint, resume=True) as resumed:  # from the log
        assert resumed.stored_episodes == 2
        np.testing.assert_array_equal(marked(resumed), live)


def test_random_bytes_on_every_key_leave_the_learner_healthy(learner, worker):
    keys = Keys("icac")
    _hello(worker, keys)
    acks = _Acks(worker, keys)
    rng = np.random.default_rng(7)
    blobs = [rng.bytes(int(n)) for n in rng.integers(0, 3000, 40)]
    for blob in blobs:
        for key in (keys.episode("w9"), keys.eval_result("w9"), keys.stats("w9"), keys.policy):
            worker.put(key, blob, **RELIABLE)
        for selector in (keys.hello, keys.policy):
            for reply in worker.get(selector, payload=blob, timeout=5.0):
                assert reply.ok is None or selector == keys.policy  # hello: an error reply
    worker.put(keys.episode("w9"), encode(_episode(0)), **RELIABLE)
    wait_for(lambda: any(a.seq == 0 and a.status == "stored" for a in acks.got), 60, "the ack")
    assert learner.stored_episodes == 1
    assert sum(learner.rejects.counts.values()) >= len(blobs)


def test_a_test_trial_due_past_the_checkpoint_is_served_after_resume(
    tmp_path, endpoint, worker, session_factory
):
    cfg = CONFIG.model_copy(deep=True)
    cfg.schedule.eval_every = 2
    cfg.schedule.checkpoint_every = 1000
    cfg.agent.rate.min_size = 1
    run_dir = tmp_path / "run"
    keys = Keys("icac")
    with running_learner(cfg, run_dir, endpoint):
        _hello(worker, keys)
        acks = _Acks(worker, keys)
        for seq in range(2):
            worker.put(keys.episode("w9"), encode(_episode(seq)), **RELIABLE)
        acks.wait(2)
    shutil.rmtree(run_dir / "checkpoints")  # a crash before the first checkpoint: the log only
    with running_learner(cfg, run_dir, endpoint, resume=True) as resumed:
        (version,) = resumed.schedule.pinned_versions  # the trial at 2 episodes, due again
        wait_for(lambda: resumed.core.updates > version, 120, "training past the trial's policy")
        evaluator = session_factory(connect=(endpoint,))  # as the worker the trial goes to
        (reply,) = wait_for(
            lambda: list(evaluator.get(f"{keys.policy}?version={version}", timeout=5.0)),
            30,
            "a reply to the policy query",
        )
    assert reply.ok is not None, reply.err.payload.to_string()
    assert decode(reply.ok.payload.to_bytes(), PolicyMsg).version == version
