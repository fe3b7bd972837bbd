"""The shared worker runtime against a hand-driven learner: join, held and stored acks, resends,
sync runs' wait for the acked policy, a learner that comes back with lower policy versions."""

from __future__ import annotations

import dataclasses
import logging
import threading
import time

import numpy as np
from conftest import wait_for

from icac.agent.actor_core import ActorCore
from icac.agent.episode import Episode
from icac.agent.learner_core import LearnerCore
from icac.protocol.codec import decode, encode
from icac.protocol.keys import LEARNER_ID, Keys
from icac.protocol.messages import AckMsg, EpisodeMsg, HelloMsg, WelcomeMsg
from icac.services.config import RunConfig, build_config
from icac.services.learner import LearnerService
from icac.services.outbox import MemoryOutbox
from icac.services.transport import RELIABLE
from icac.services.worker_runtime import WorkerRuntime

CFG = build_config(preset_name="tiny", env="dot", reward="dense", algo="cacla", seed=0)


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _episode(cfg: RunConfig, rng: np.random.Generator) -> Episode:
    return Episode(
        rng.integers(0, 255, (3, *cfg.obs_shape), dtype=np.uint8),
        rng.uniform(-1, 1, (2, 2)).astype(np.float32),
        np.zeros(2, dtype=np.float32),
        terminated=False,
        success=False,
    )


def _answer_hello(cfg: RunConfig, next_seq: int = 0):
    """A hand-driven learner's hello queryable: checks the hello, welcomes with `cfg`."""

    def answer(query) -> None:
        decode(query.payload.to_bytes(), HelloMsg)
        welcome = WelcomeMsg(
            run="icac", next_seq=next_seq, policy_version=0, config_json=cfg.to_json()
        )
        query.reply(Keys("icac").hello, encode(welcome))

    return answer


def test_held_ack_keeps_the_episode_and_backs_off_until_the_stored_ack(endpoint, session_factory):
    keys = Keys("icac")
    learner = session_factory(listen=(endpoint,))
    received: list[EpisodeMsg] = []

    queryable = learner.declare_queryable(keys.hello, _answer_hello(CFG, next_seq=3))
    sub = learner.declare_subscriber(
        keys.episode("w9"), lambda s: received.append(decode(s.payload.to_bytes(), EpisodeMsg))
    )
    clock = FakeClock()
    runtime = WorkerRuntime(
        session_factory(connect=(endpoint,)), "icac", "w9", "sim", MemoryOutbox(), clock=clock
    )
    try:
        cfg = runtime.join(lambda: False)
        assert cfg == CFG
        runtime.attach(ActorCore(cfg.agent, cfg.obs_shape, 2, np.full(2, 90.0)))
        episode = _episode(cfg, np.random.default_rng(0))
        assert runtime.submit(episode, truncated=True, should_stop=lambda: False) == 3
        wait_for(lambda: len(received) == 1, 10, "the episode")

        def ack(status: str) -> None:
            msg = AckMsg(worker_id="w9", seq=3, status=status)
            learner.put(keys.ack("w9"), encode(msg), **RELIABLE)

        ack("held")
        wait_for(lambda: runtime.pump(), 10, "the held ack")  # pump is busy once it takes it
        clock.now = cfg.transport.resend_after_s + 1  # past the normal resend time...
        runtime.pump()
        assert runtime.unacked == 1 and runtime.counters.resends == 0  # ...but held: not resent
        clock.now += cfg.transport.max_resend_after_s
        runtime.pump()
        assert runtime.counters.resends == 1  # the long wait is over: resent
        wait_for(lambda: len(received) == 2, 10, "the resend after the long wait")
        assert received[1] == received[0]
        ack("stored")
        wait_for(lambda: runtime.pump() and runtime.unacked == 0, 10, "the stored ack")
    finally:
        runtime.close()
        sub.undeclare()
        queryable.undeclare()


def test_sync_worker_waits_for_the_acked_policy_asks_for_it_and_gives_up_late(
    endpoint, session_factory, caplog
):
    """transport.sync: ready_to_act returns only once the policy the ack names is loaded; a
    policy that never comes holds the worker for max_resend_after_s, then it acts with its own."""
    cfg = RunConfig.model_validate(
        CFG.model_dump() | {"transport": {"sync": True, "window": 2, "max_resend_after_s": 1.5}}
    )
    keys = Keys("icac")
    learner = session_factory(listen=(endpoint,))
    received: list[EpisodeMsg] = []
    snapshot = LearnerCore(cfg.agent, cfg.obs_shape, 2).policy_snapshot()
    served = {"version": 0}  # what the policy queryable answers; nothing is published

    def answer_policy(query) -> None:
        version = dataclasses.replace(snapshot, version=served["version"])
        query.reply(keys.policy, LearnerService._encode_policy(version))

    queryables = [
        learner.declare_queryable(keys.hello, _answer_hello(cfg)),
        learner.declare_queryable(keys.policy, answer_policy),
    ]
    sub = learner.declare_subscriber(
        keys.episode("w9"), lambda s: received.append(decode(s.payload.to_bytes(), EpisodeMsg))
    )
    runtime = WorkerRuntime(
        session_factory(connect=(endpoint,)), "icac", "w9", "sim", MemoryOutbox()
    )
    try:
        runtime.join(lambda: False)
        actor = ActorCore(cfg.agent, cfg.obs_shape, 2, np.full(2, 90.0))
        runtime.attach(actor)
        runtime.fetch_policy(lambda: False)
        rng = np.random.default_rng(0)

        def submit_in_thread() -> threading.Thread:
            def submit_then_wait() -> None:
                runtime.submit(_episode(cfg, rng), truncated=True, should_stop=lambda: False)
                assert runtime.ready_to_act(lambda: False)

            thread = threading.Thread(target=submit_then_wait)
            thread.start()
            return thread

        def ack(seq: int, version: int) -> None:
            msg = AckMsg(worker_id="w9", seq=seq, status="stored", policy_version=version)
            learner.put(keys.ack("w9"), encode(msg), **RELIABLE)

        thread = submit_in_thread()  # window 2, but a sync run waits for each ack to act
        wait_for(lambda: len(received) == 1, 10, "the first episode")
        thread.join(0.5)
        assert thread.is_alive(), "ready to act before the ack"
        served["version"] = 3
        ack(0, 3)
        thread.join(10)
        assert not thread.is_alive() and actor.version == 3  # asked the learner for it

        with caplog.at_level(logging.WARNING, logger="icac.services.worker_runtime"):
            thread = submit_in_thread()
            wait_for(lambda: len(received) == 2, 10, "the second episode")
            ack(1, 9)  # a version the learner never serves
            thread.join(0.5)
            assert thread.is_alive(), "ready before policy 9 or the time limit"
            thread.join(10)
        assert not thread.is_alive() and actor.version == 3
        assert "policy 9 named by an ack did not arrive" in caplog.text
    finally:
        runtime.close()
        sub.undeclare()
        for queryable in queryables:
            queryable.undeclare()


def test_a_returned_learner_replaces_the_policy_though_its_version_is_lower(
    endpoint, session_factory
):
    """A learner resumed from an older checkpoint counts versions from there (2 here, the
    worker holds 7): once it is back the worker acts with its newest policy, not with the old
    learner's last publish still in the channel (9), and then follows its versions up."""
    keys = Keys("icac")
    learner = session_factory(listen=(endpoint,))
    first = LearnerCore(CFG.agent, CFG.obs_shape, 2).policy_snapshot()

    def policy(version: int, shift: float) -> bytes:
        tensors = {k: v + np.float32(shift) for k, v in first.tensors.items()}
        return LearnerService._encode_policy(
            dataclasses.replace(first, version=version, tensors=tensors)
        )

    served = {"policy": policy(7, 0.0)}

    queryables = [
        learner.declare_queryable(keys.hello, _answer_hello(CFG)),
        learner.declare_queryable(keys.policy, lambda q: q.reply(keys.policy, served["policy"])),
    ]
    token = learner.liveliness().declare_token(keys.alive("learner", LEARNER_ID))
    runtime = WorkerRuntime(
        session_factory(connect=(endpoint,)), "icac", "w9", "sim", MemoryOutbox()
    )
    actor = ActorCore(CFG.agent, CFG.obs_shape, 2, np.full(2, 90.0))

    def pump_until(condition, what: str) -> None:
        def pumped() -> bool:
            runtime.pump()
            return condition()

        wait_for(pumped, 10, what)

    def weights_shift() -> float:
        name, start = next(iter(first.tensors.items()))
        return float((actor.policy.state_dict()[name].numpy() - start).mean())

    try:
        runtime.join(lambda: False)
        runtime.attach(actor)
        runtime.fetch_policy(lambda: False)
        assert actor.version == 7
        learner.put(keys.policy, policy(9, 9.0), **RELIABLE)  # the old learner's last publish
        time.sleep(0.5)
        token.undeclare()  # the learner dies ...
        pump_until(lambda: not runtime.learner_present, "the learner leaving")
        served["policy"] = policy(2, 2.0)  # ... and resumes from a checkpoint of update 2
        token = learner.liveliness().declare_token(keys.alive("learner", LEARNER_ID))
        pump_until(lambda: runtime.learner_present, "the learner's return")
        assert runtime.refresh_policy()
        assert actor.version == 2 and abs(weights_shift() - 2.0) < 1e-5
        assert not runtime.refresh_policy()  # the old learner's publish was dropped
        learner.put(keys.policy, policy(3, 3.0), **RELIABLE)
        wait_for(runtime.refresh_policy, 10, "the returned learner's next policy")
        assert actor.version == 3 and abs(weights_shift() - 3.0) < 1e-5
        learner.put(keys.policy, policy(2, 2.0), **RELIABLE)
        time.sleep(0.5)
        assert not runtime.refresh_policy() and actor.version == 3  # newer only again
    finally:
        runtime.close()
        token.undeclare()
        for queryable in queryables:
            queryable.undeclare()
