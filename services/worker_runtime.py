"""The runtime every worker shares (sim or robot): join, policies, outbox with acks, test trials.

A worker adds only its environment and its cycle:

    runtime = WorkerRuntime(session, run, worker_id, "sim", MemoryOutbox())
    cfg = runtime.join(stop)                      # waits for a learner, takes its RunConfig
    runtime.attach(ActorCore(cfg.agent, ...))     # then fetch_policy(stop)
    loop: runtime.next_eval() / runtime.ready_to_act(stop) / runtime.refresh_policy() / act /
          runtime.submit(episode, stop)

Delivery is at-least-once (protocol/README.md): an episode stays in the outbox until its ack; it is
resent after ``resend_after_s`` with exponential backoff; at most ``window`` are unacked, and
``submit`` blocks while the window is full, which is what holds a worker back when the learner is
behind on training. With ``transport.sync``, ``ready_to_act`` (before each training episode)
waits until every sent episode is acked and the policy the acks name (trained on them) is
loaded: Algorithm 1's act–store–train loop.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import zenoh

from icac.agent.actor_core import ActorCore
from icac.agent.episode import Episode
from icac.agent.policy import PolicySnapshot
from icac.protocol.arrays import Array
from icac.protocol.codec import DecodeError, decode, encode
from icac.protocol.keys import Keys
from icac.protocol.messages import (
    AckMsg,
    EpisodeMsg,
    EvalRequestMsg,
    EvalResultMsg,
    HelloMsg,
    PolicyMsg,
    StatsMsg,
    WelcomeMsg,
)
from icac.protocol.validation import validate_policy
from icac.services.config import RunConfig, TransportConfig
from icac.services.outbox import Outbox
from icac.services.transport import LATEST, RELIABLE

log = logging.getLogger(__name__)

StopFn = Callable[[], bool]


class LearnerRefused(RuntimeError):
    """The learner answered the join with an error (e.g. another architecture); not retried."""


@dataclass
class _Unacked:
    sent_at: float
    backoff: float


@dataclass
class WorkerCounters:
    """What a worker reports in its StatsMsg."""

    episodes: int = 0
    env_steps: int = 0
    resends: int = 0
    started: float = field(default_factory=time.monotonic)


class WorkerRuntime:
    """Join, policies, episodes with acks and resends, eval requests; no env, no hardware."""

    def __init__(
        self,
        session: zenoh.Session,
        run: str,
        worker_id: str,
        kind: str,
        outbox: Outbox,
        *,
        clock: Callable[[], float] = time.monotonic,
        join_timeout_s: float = 2.0,
    ) -> None:
        self.session = session
        self.keys = Keys(run)
        self.worker_id = worker_id
        self.kind = kind
        self.outbox = outbox
        self.clock = clock
        self.join_timeout_s = join_timeout_s
        self.transport = TransportConfig()
        self.counters = WorkerCounters()
        self.actor: ActorCore | None = None
        self.learner_present = False
        self._seq = outbox.next_seq()
        self._acked_version = -1  # the newest policy version an ack named (transport.sync)
        self._learner_restarted = False  # came back: its policy replaces ours, whatever version
        self._unacked: dict[int, _Unacked] = {}
        self._eval_queue: deque[EvalRequestMsg] = deque()
        k = self.keys
        self._token = session.liveliness().declare_token(k.alive(kind, worker_id))
        self._acks = session.declare_subscriber(k.ack(worker_id), zenoh.handlers.FifoChannel(256))
        self._policies = session.declare_subscriber(k.policy, zenoh.handlers.RingChannel(1))
        self._evals = session.declare_subscriber(
            k.eval_request(worker_id), zenoh.handlers.FifoChannel(16)
        )
        self._learner_alive = session.liveliness().declare_subscriber(
            f"{k.prefix}/alive/learner/*", zenoh.handlers.FifoChannel(64), history=True
        )

    # ---- joining and policies --------------------------------------------------------------

    def join(self, should_stop: StopFn) -> RunConfig:
        """Say hello until a learner answers; returns the learner's run config.

        Logs once every 10 s while no learner is reachable. The next seq is the larger of the
        learner's count and this worker's outbox (episodes kept across restarts).
        """
        hello = encode(HelloMsg(worker_id=self.worker_id, worker_kind=self.kind))
        last_log = -1e9
        while not should_stop():
            welcome = self._ask_hello(hello)
            if welcome is not None:
                cfg = RunConfig.model_validate_json(welcome.config_json)
                self.transport = cfg.transport
                self._seq = max(self._seq, welcome.next_seq)
                self.learner_present = True
                log.info("joined run %r as %s (next seq %d)", cfg.run, self.worker_id, self._seq)
                for seq, _ in self.outbox.items():  # kept from an earlier start: send again now
                    self._unacked[seq] = _Unacked(-1e9, self.transport.resend_after_s)
                return cfg
            if self.clock() - last_log > 10.0:
                log.info("waiting for a learner on run %r ...", self.keys.run)
                last_log = self.clock()
        raise InterruptedError("stopped before a learner answered")

    def attach(self, actor: ActorCore) -> None:
        """Give the runtime the actor it loads policies into (built from the joined config)."""
        self.actor = actor

    def fetch_policy(self, should_stop: StopFn) -> None:
        """Block until the newest policy is loaded (a get on the learner's queryable)."""
        while not should_stop():
            msg = self._get_policy(None)
            if msg is not None and self._apply(msg):
                return
            time.sleep(0.2)
        raise InterruptedError("stopped before a policy arrived")

    def refresh_policy(self) -> bool:
        """Apply the newest published policy, if newer than ours (latest-only channel).

        After the learner came back, its newest policy is asked for and applied whatever its
        version: a learner resumed from a checkpoint counts versions from that checkpoint's
        updates, which may be below the policy this worker holds.
        """
        if self._learner_restarted:
            return self._adopt_restarted_learners_policy()
        sample = self._policies.try_recv()
        if sample is None:
            return False
        try:
            msg = decode(sample.payload.to_bytes(), PolicyMsg, max_bytes=PolicyMsg.max_bytes)
        except DecodeError as err:
            log.warning("ignored an invalid policy message: %s", err)
            return False
        return self._apply(msg)

    def policy_for(self, version: int) -> PolicySnapshot | None:
        """A specific policy version (for a test trial), asked from the learner."""
        msg = self._get_policy(version)
        return None if msg is None else self._snapshot(msg)

    # ---- episodes --------------------------------------------------------------------------

    def submit(self, episode: Episode, *, truncated: bool, should_stop: StopFn) -> int:
        """Send a finished episode and block while the unacked window is full; returns its seq."""
        assert self.actor is not None, "attach() an actor first"
        seq = self._seq
        self._seq += 1
        msg = EpisodeMsg(
            worker_id=self.worker_id,
            worker_kind=self.kind,
            seq=seq,
            policy_version=max(self.actor.version, 0),
            obs=Array.from_numpy(episode.obs),
            actions=Array.from_numpy(episode.actions),
            rewards=Array.from_numpy(episode.rewards),
            terminated=episode.terminated,
            truncated=truncated,
            success=episode.success,
            env_steps_per_s=self.steps_per_s,
        )
        payload = encode(msg)
        self.outbox.put(seq, payload)
        self._send(seq, payload)
        self.counters.episodes += 1
        self.counters.env_steps += episode.length
        while len(self.outbox) >= self.transport.window and not should_stop():
            if self._eval_waiting():  # a test trial must not wait behind training acks
                break
            if not self.pump():
                time.sleep(0.002)
        self.pump()
        return seq

    def ready_to_act(self, should_stop: StopFn) -> bool:
        """Whether the next training episode may start; True at once unless ``transport.sync``.

        Sync: waits until every sent episode is acked and the policy the acks name is loaded;
        False when a test trial came first (run it, then ask again) or on stop.
        """
        if not self.transport.sync:
            return True
        while len(self.outbox) and not should_stop():
            if self._eval_waiting():
                return False
            if not self.pump():
                time.sleep(0.002)
        self._await_trained_policy(should_stop)
        return not should_stop()

    def _await_trained_policy(self, should_stop: StopFn) -> None:
        """transport.sync: load the policy the last ack named before acting again; asks the
        learner for it each second, and acts with what it has after ``max_resend_after_s``."""
        assert self.actor is not None
        deadline = self.clock() + self.transport.max_resend_after_s
        ask_at = self.clock() + 1.0
        while self.actor.version < self._acked_version and not should_stop():
            if self.refresh_policy():
                continue
            now = self.clock()
            if now >= deadline:
                log.warning(
                    "policy %d named by an ack did not arrive in %.0f s; acting with policy %d",
                    self._acked_version,
                    self.transport.max_resend_after_s,
                    self.actor.version,
                )
                self._acked_version = self.actor.version  # e.g. a learner resumed from before it
                return
            if now >= ask_at:
                msg = self._get_policy(None)
                if msg is not None:
                    self._apply(msg)
                ask_at = now + 1.0
            else:
                time.sleep(0.001)

    def pump(self) -> bool:
        """Take acks, note the learner coming and going, resend what timed out."""
        busy = self._take_acks()
        busy |= self._watch_learner()
        now = self.clock()
        items = dict(self.outbox.items()) if self._due(now) else {}
        for seq, payload in items.items():
            state = self._unacked.setdefault(seq, _Unacked(now, self.transport.resend_after_s))
            if now - state.sent_at >= state.backoff:
                self._send(seq, payload, resend=True)
                busy = True
        return busy

    def drain(self, should_stop: StopFn, timeout_s: float) -> bool:
        """Wait until every sent episode is acked (or timeout); True when the outbox is empty."""
        deadline = self.clock() + timeout_s
        while len(self.outbox) and self.clock() < deadline and not should_stop():
            if not self.pump():
                time.sleep(0.005)
        return len(self.outbox) == 0

    @property
    def unacked(self) -> int:
        return len(self.outbox)

    @property
    def next_seq(self) -> int:
        """The seq the next episode gets: after ``join``, 0 for a worker new to the run."""
        return self._seq

    @property
    def steps_per_s(self) -> float:
        elapsed = time.monotonic() - self.counters.started
        return self.counters.env_steps / elapsed if elapsed > 0 else 0.0

    # ---- test trials and stats -------------------------------------------------------------

    def next_eval(self) -> EvalRequestMsg | None:
        """The next test trial the learner asked this worker for, if any."""
        return self._eval_queue.popleft() if self._eval_waiting() else None

    def _eval_waiting(self) -> bool:
        while (sample := self._evals.try_recv()) is not None:
            try:
                request = decode(sample.payload.to_bytes(), EvalRequestMsg)
            except DecodeError as err:
                log.warning("ignored an invalid eval request: %s", err)
                continue
            if request.worker_id == self.worker_id:
                self._eval_queue.append(request)
        return bool(self._eval_queue)

    def send_eval_result(
        self, request: EvalRequestMsg, returns: list[float], successes: list[bool]
    ) -> None:
        result = EvalResultMsg(
            eval_id=request.eval_id,
            worker_id=self.worker_id,
            policy_version=request.policy_version,
            targets=list(request.targets),
            returns=returns,
            successes=successes,
        )
        self.session.put(self.keys.eval_result(self.worker_id), encode(result), **RELIABLE)

    def publish_stats(self) -> None:
        stats = StatsMsg(
            worker_id=self.worker_id,
            worker_kind=self.kind,
            episodes=self.counters.episodes,
            env_steps=self.counters.env_steps,
            env_steps_per_s=self.steps_per_s,
            policy_version=max(self.actor.version if self.actor else 0, 0),
            unacked=self.unacked,
            resends=self.counters.resends,
        )
        self.session.put(self.keys.stats(self.worker_id), encode(stats), **LATEST)

    def close(self) -> None:
        for entity in (self._learner_alive, self._evals, self._policies, self._acks, self._token):
            entity.undeclare()

    # ---- internals -------------------------------------------------------------------------

    def _ask_hello(self, hello: bytes) -> WelcomeMsg | None:
        replies = self.session.get(self.keys.hello, payload=hello, timeout=self.join_timeout_s)
        for reply in replies:
            if reply.ok is not None:
                try:
                    return decode(reply.ok.payload.to_bytes(), WelcomeMsg)
                except DecodeError as err:
                    log.warning("ignored an invalid welcome: %s", err)
            elif not _is_timeout(reply.err):  # a timeout means busy, not refused: ask again
                raise LearnerRefused(f"the learner refused this worker: {reply.err.payload}")
        return None

    def _get_policy(self, version: int | None) -> PolicyMsg | None:
        selector = self.keys.policy if version is None else f"{self.keys.policy}?version={version}"
        for reply in self.session.get(selector, timeout=10.0):
            if reply.ok is None:
                log.warning("policy query failed: %s", reply.err.payload.to_string())
                continue
            try:
                return decode(reply.ok.payload.to_bytes(), PolicyMsg)
            except DecodeError as err:
                log.warning("ignored an invalid policy reply: %s", err)
        return None

    def _snapshot(self, msg: PolicyMsg) -> PolicySnapshot:
        assert self.actor is not None
        tensors = {k: v.copy() for k, v in validate_policy(msg, self.actor.shapes).items()}
        return PolicySnapshot(msg.version, msg.fingerprint, msg.algo, tensors)

    def _apply(self, msg: PolicyMsg, *, newer_only: bool = True) -> bool:
        """Load a policy message into the actor; a mismatch is fatal (raised), stale is ignored."""
        try:
            snapshot = self._snapshot(msg)
        except DecodeError as err:
            log.warning("ignored an invalid policy: %s", err)
            return False
        assert self.actor is not None
        return self.actor.load(snapshot, newer_only=newer_only)

    def _adopt_restarted_learners_policy(self) -> bool:
        """Drop what the policy channel holds (it may be the old learner's last), then ask the
        learner for its newest and apply it; tried again next time if no valid one comes."""
        assert self.actor is not None
        while self._policies.try_recv() is not None:
            pass
        msg = self._get_policy(None)
        if msg is None or not self._apply(msg, newer_only=False):
            return False
        self._learner_restarted = False
        log.info("acting with the returned learner's policy %d", self.actor.version)
        return True

    def _send(self, seq: int, payload: bytes, resend: bool = False) -> None:
        now = self.clock()
        state = self._unacked.get(seq)
        if resend and state is not None:
            state.sent_at = now
            state.backoff = min(state.backoff * 2, self.transport.max_resend_after_s)
            self.counters.resends += 1
        else:
            self._unacked[seq] = _Unacked(now, self.transport.resend_after_s)
        self.session.put(self.keys.episode(self.worker_id), payload, **RELIABLE)

    def _due(self, now: float) -> bool:
        return any(now - s.sent_at >= s.backoff for s in self._unacked.values())

    def _take_acks(self) -> bool:
        busy = False
        while (sample := self._acks.try_recv()) is not None:
            busy = True
            try:
                ack = decode(sample.payload.to_bytes(), AckMsg)
            except DecodeError as err:
                log.warning("ignored an invalid ack: %s", err)
                continue
            if ack.worker_id != self.worker_id:
                continue
            if ack.status == "held":  # the learner has it but is behind: resend only much later
                state = self._unacked.get(ack.seq)
                if state is not None:
                    state.sent_at, state.backoff = self.clock(), self.transport.max_resend_after_s
            elif self.outbox.remove(ack.seq):
                self._unacked.pop(ack.seq, None)
                if ack.policy_version is not None:
                    self._acked_version = max(self._acked_version, ack.policy_version)
        return busy

    def _watch_learner(self) -> bool:
        busy = False
        while (sample := self._learner_alive.try_recv()) is not None:
            busy = True
            present = sample.kind == zenoh.SampleKind.PUT
            if present and not self.learner_present:
                log.info("learner is back: resending %d unacked episodes", len(self.outbox))
                for state in self._unacked.values():  # resend now, reset the backoff
                    state.sent_at = -1e9
                    state.backoff = self.transport.resend_after_s
                self._learner_restarted = True  # its versions may restart below ours
                self._acked_version = -1
            elif not present and self.learner_present:
                log.warning("learner left; keeping %d unacked episodes", len(self.outbox))
            self.learner_present = present
        return busy


def _is_timeout(err: zenoh.ReplyError) -> bool:
    """Zenoh's own error reply to a query that outlived its timeout: "Timeout", made by this
    session (as a string) or by the learner's (as bytes). The learner's refusals say "rejected"."""
    return err.payload.to_bytes() == b"Timeout"


def eval_returns(episodes: list[Episode]) -> tuple[list[float], list[bool]]:
    """Total extrinsic return and success of each test episode."""
    return [float(np.sum(ep.rewards)) for ep in episodes], [bool(ep.success) for ep in episodes]
