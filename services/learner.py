"""The learner service: the agent's LearnerCore wired to Zenoh, the run directory and the clock.

One thread runs everything that touches the core (``run``); Zenoh delivers into bounded channels
(callbacks never block or call Zenoh, NOTES.md). Each loop turn: answer queries, note joins and
leaves, take eval results, move received episodes into ``pending`` (decode + validate), then either
store one pending episode (when the rate limiter allows an insert) or train one update.

Storing an episode: score (φ, ITM, r_int) → append to the episode log (fsync) → replay insert →
``episode`` metrics line → ack. A crash after the ack therefore loses nothing, and ``--resume``
rebuilds the replay from the log. With ``transport.sync`` the ack waits until the updates the
episode is owed are done and carries the version of the policy they made (Algorithm 1's loop).
"""

from __future__ import annotations

import logging
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import zenoh

from icac.agent.episode import Episode
from icac.agent.learner_core import LearnerCore, ScoredEpisode
from icac.agent.policy import PolicySnapshot
from icac.protocol.arrays import Array
from icac.protocol.codec import DecodeError, RejectReason, decode, encode
from icac.protocol.keys import LEARNER_ID, Keys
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
from icac.protocol.validation import (
    EpisodeSpec,
    validate_episode,
    validate_eval_result,
    validate_key,
)
from icac.services.checkpoint import load_checkpoint, save_checkpoint
from icac.services.config import RunConfig, env_spec
from icac.services.episode_log import EpisodeLog, LoggedEpisode
from icac.services.eval_schedule import EvalSchedule, EvalTrial
from icac.services.metrics import Kind, MetricsLog
from icac.services.rejections import RejectCounter
from icac.services.sequence import SeqTracker
from icac.services.transport import LATEST, RELIABLE

log = logging.getLogger(__name__)

PENDING_LIMIT = 64  # decoded episodes waiting for the rate limiter, at most


class LearnerObserver(Protocol):
    """Sees every metrics line and every stored episode (the Rerun recorder is one)."""

    def on_record(self, record: dict[str, Any], learner: LearnerService) -> None: ...
    def on_episode(
        self, record: dict[str, Any], episode: Episode, learner: LearnerService
    ) -> None: ...


@dataclass(frozen=True)
class _Pending:
    """A decoded, validated episode waiting for the rate limiter to allow its insert."""

    msg: EpisodeMsg
    episode: Episode


class LearnerService:
    """Receives episodes, trains, publishes policies, schedules test trials, checkpoints."""

    def __init__(
        self,
        cfg: RunConfig,
        run_dir: Path,
        session: zenoh.Session,
        *,
        resume: bool = False,
        observers: Sequence[LearnerObserver] = (),
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.cfg = cfg
        self.run_dir = Path(run_dir)
        self.session = session
        self.clock = clock
        self.observers = tuple(observers)
        self.keys = Keys(cfg.run)
        spec = env_spec(cfg.env.name)
        self.spec = EpisodeSpec(cfg.obs_shape, spec.action_dim, spec.max_steps)
        self.core = LearnerCore(cfg.agent, cfg.obs_shape, spec.action_dim)
        self.seqs = SeqTracker()
        self.schedule = EvalSchedule(cfg.schedule.eval_every, cfg.schedule.eval_episodes)
        self.rejects = RejectCounter(clock=clock)
        self.metrics = MetricsLog(self.run_dir / "metrics.jsonl")
        self.pending: deque[_Pending] = deque()
        self.stored_episodes = 0
        self.workers: dict[str, str] = {}  # alive worker id → role (sim | robot)
        self._pinned: dict[int, bytes] = {}  # eval policy versions still to be served
        self._latest: tuple[int, bytes] | None = None
        # transport.sync: stored episodes (and the count they made) whose ack waits for training
        self._acks_after_training: list[tuple[EpisodeMsg, int]] = []
        if resume:
            self._resume()
        self.log = EpisodeLog(self.run_dir)
        self._declare()

    # ---- wiring ----------------------------------------------------------------------------

    def _declare(self) -> None:
        s, k = self.session, self.keys
        self._episodes = s.declare_subscriber(k.episode_any, zenoh.handlers.FifoChannel(256))
        self._eval_results = s.declare_subscriber(k.eval_result_any, zenoh.handlers.FifoChannel(64))
        self._stats = s.declare_subscriber(k.stats_any, zenoh.handlers.RingChannel(64))
        self._alive = s.liveliness().declare_subscriber(
            k.alive_any, zenoh.handlers.FifoChannel(256), history=True
        )
        self._policy_queries = s.declare_queryable(k.policy, zenoh.handlers.FifoChannel(64))
        self._hello_queries = s.declare_queryable(k.hello, zenoh.handlers.FifoChannel(64))
        self._policy_pub = s.declare_publisher(k.policy, **LATEST)
        self._token = s.liveliness().declare_token(k.alive("learner", LEARNER_ID))
        self.publish_policy()

    def close(self) -> None:
        """Undeclare everything this service declared; the session is the caller's to close."""
        for entity in (
            self._token,
            self._policy_pub,
            self._hello_queries,
            self._policy_queries,
            self._alive,
            self._stats,
            self._eval_results,
            self._episodes,
        ):
            entity.undeclare()
        self.log.close()
        self.metrics.close()

    # ---- main loop -------------------------------------------------------------------------

    @property
    def done(self) -> bool:
        """The episode budget is stored, every owed update is done and no test trial is left."""
        return (
            self.stored_episodes >= self.cfg.schedule.episodes
            and not self.core.can_train()
            and not self._acks_after_training
            and self.schedule.pending == 0
        )

    def step(self) -> bool:
        """One loop turn; returns False when there was nothing to do (the caller may sleep)."""
        busy = self._answer_queries()
        if self._acks_after_training and not self.core.can_train():
            self._ack_trained()
        busy |= self._track_liveliness()
        busy |= self._take_eval_results()
        self._take_stats()
        busy |= self._receive_episodes()
        self._assign_eval()
        if self.pending and self._budget_left() and self.core.can_insert(self._next_length()):
            self._store(self.pending.popleft())
            return True
        if self.core.can_train():
            self._train()
            return True
        return busy

    def run(self, should_stop: Callable[[], bool]) -> None:
        """Loop until ``should_stop()`` or the run is done; always ends with a checkpoint."""
        try:
            while not should_stop() and not self.done:
                if not self.step():
                    time.sleep(0.002)
        finally:
            self.checkpoint()
            self.publish_policy()
            if self._acks_after_training:
                self._ack_trained()
        if self.done:
            self._emit(
                "event", what="finished", episodes=self.stored_episodes, updates=self.core.updates
            )

    def _budget_left(self) -> bool:
        return self.stored_episodes < self.cfg.schedule.episodes

    def _next_length(self) -> int:
        return self.pending[0].episode.length

    # ---- episodes --------------------------------------------------------------------------

    def _receive_episodes(self) -> bool:
        got = False
        while len(self.pending) < PENDING_LIMIT:
            sample = self._episodes.try_recv()
            if sample is None:
                break
            got = True
            key = str(sample.key_expr)
            try:
                pending = self._decode_episode(key, sample.payload)
            except DecodeError as err:
                self._reject(err.reason, key, str(err))
                continue
            if pending is not None:
                self.pending.append(pending)
        return got

    def _decode_episode(self, key: str, payload: zenoh.ZBytes) -> _Pending | None:
        if len(payload) > EpisodeMsg.max_bytes:  # before copying or unpacking anything
            raise DecodeError(RejectReason.OVERSIZE, f"{len(payload)} bytes")
        msg = decode(payload.to_bytes(), EpisodeMsg)
        validate_key(self.keys, key, "episode", msg.worker_id)
        _, _, rewards = validate_episode(msg, self.spec)
        if self.seqs.is_stored(msg.worker_id, msg.seq):
            if not _holds([m for m, _ in self._acks_after_training], msg):  # its ack will follow
                self._ack(msg, "duplicate")
            return None
        if self._is_pending(msg) or not self.core.can_insert(rewards.shape[0]):
            self._ack(msg, "held")  # the worker keeps it and backs off its resends
        if self._is_pending(msg):
            return None
        return _Pending(msg, episode_of(msg))

    def _is_pending(self, msg: EpisodeMsg) -> bool:
        return _holds([p.msg for p in self.pending], msg)

    def _store(self, pending: _Pending) -> None:
        """Score → durable log → replay → metrics line → ack (in this order, module doc)."""
        msg = pending.msg
        scored = self.core.score(pending.episode)
        self.log.append(LoggedEpisode.build(msg, scored.rewards_int, scored.rewards_total))
        self.core.store(scored)
        self.seqs.mark(msg.worker_id, msg.seq)
        self.stored_episodes += 1
        record = self._emit(
            "episode",
            worker=msg.worker_id,
            source=msg.worker_kind,
            seq=msg.seq,
            policy_version=msg.policy_version,
            updates=self.core.updates,  # policy_version's lag behind the learner: the difference
            episodes=self.stored_episodes,
            return_ext=float(pending.episode.rewards.sum()),
            return_int=float(scored.rewards_int.sum()),
            return_total=float(scored.rewards_total.sum()),
            steps=pending.episode.length,
            success=bool(msg.success),
            action_at_bound=pending.episode.action_at_bound(),
            joints_at_bound=pending.episode.joints_at_bound(),
            **self.core.map_size(),
        )
        for observer in self.observers:
            observer.on_episode(record, pending.episode, self)
        if self.cfg.transport.sync:  # acked, and its test trial pinned, after its updates (step)
            self._acks_after_training.append((msg, self.stored_episodes))
        else:
            self._ack(msg, "stored")
            self._after_stored(self.stored_episodes)

    def _after_stored(self, episodes: int) -> None:
        """The test trial due at ``episodes`` stored episodes, a checkpoint."""
        self._schedule_trial(episodes)
        if episodes % self.cfg.schedule.checkpoint_every == 0:
            self.checkpoint()

    def _schedule_trial(self, episodes: int) -> None:
        """The test trial due at ``episodes`` stored episodes, if any, on the policy now: kept
        (pinned) to be served to its worker until the trial is done."""
        trial = self.schedule.on_training_episodes(episodes, self.core.updates)
        if trial is not None:
            self._pinned[trial.policy_version] = self._encode_policy(self.core.policy_snapshot())

    def _ack(self, msg: EpisodeMsg, status: str, policy_version: int | None = None) -> None:
        named = {} if policy_version is None else {"policy_version": policy_version}
        ack = AckMsg(worker_id=msg.worker_id, seq=msg.seq, status=status, **named)
        self.session.put(self.keys.ack(msg.worker_id), encode(ack), **RELIABLE)

    def _ack_trained(self) -> None:
        """transport.sync: publish the policy trained on the stored episodes, ack them with its
        version, which their workers act their next episodes with, and test it where a trial is
        due (Algorithm 1's loop: act, store, train, test)."""
        self.publish_policy()
        for msg, episodes in self._acks_after_training:
            self._ack(msg, "stored", policy_version=self.core.updates)
            self._after_stored(episodes)
        self._acks_after_training.clear()

    # ---- training and policies -------------------------------------------------------------

    def _train(self) -> None:
        losses = self.core.train_step()
        updates = self.core.updates
        if updates % self.cfg.schedule.metrics_every == 0:
            self._emit(
                "update",
                updates=updates,
                replay_size=len(self.core.replay),
                **{k: v for k, v in losses.items() if k != "updates"},
            )
        if updates % self.cfg.schedule.publish_every == 0:
            self.publish_policy()

    def publish_policy(self) -> None:
        """Publish the current policy (latest-only) and keep it for join-time queries."""
        snapshot = self.core.policy_snapshot()
        if self._latest is not None and self._latest[0] == snapshot.version:
            return
        payload = self._encode_policy(snapshot)
        self._latest = (snapshot.version, payload)
        self._policy_pub.put(payload)

    @staticmethod
    def _encode_policy(snapshot: PolicySnapshot) -> bytes:
        tensors = {k: Array.from_numpy(v) for k, v in snapshot.tensors.items()}
        msg = PolicyMsg(
            version=snapshot.version,
            fingerprint=snapshot.fingerprint,
            algo=snapshot.algo,
            tensors=tensors,
        )
        return encode(msg)

    # ---- queries: policy and hello ---------------------------------------------------------

    def _answer_queries(self) -> bool:
        busy = False
        while (query := self._policy_queries.try_recv()) is not None:
            busy = True
            self._answer_policy(query)
        while (query := self._hello_queries.try_recv()) is not None:
            busy = True
            self._answer_hello(query)
        return busy

    def _answer_policy(self, query: zenoh.Query) -> None:
        with query:
            wanted = query.parameters.get("version")
            if wanted is None:
                assert self._latest is not None
                query.reply(self.keys.policy, self._latest[1])
                return
            try:
                version = int(wanted)
            except ValueError:
                query.reply_err(f"version must be an integer, got {wanted!r}".encode())
                return
            if self._latest is not None and self._latest[0] == version:
                query.reply(self.keys.policy, self._latest[1])
            elif version in self._pinned:
                query.reply(self.keys.policy, self._pinned[version])
            else:
                query.reply_err(f"policy version {version} is not kept by the learner".encode())

    def _answer_hello(self, query: zenoh.Query) -> None:
        with query:
            payload = query.payload
            try:
                if payload is None:
                    raise DecodeError(RejectReason.INVALID, "hello without a payload")
                hello = decode(payload.to_bytes(), HelloMsg)
            except DecodeError as err:
                self._reject(err.reason, self.keys.hello, str(err))
                query.reply_err(f"rejected: {err}".encode())
                return
            pending = [p.msg.seq + 1 for p in self.pending if p.msg.worker_id == hello.worker_id]
            welcome = WelcomeMsg(
                run=self.cfg.run,
                next_seq=max([self.seqs.next_seq(hello.worker_id), *pending]),
                policy_version=self.core.updates,
                config_json=self.cfg.to_json(),
            )
            query.reply(self.keys.hello, encode(welcome))

    # ---- liveliness, stats, evaluation -----------------------------------------------------

    def _track_liveliness(self) -> bool:
        busy = False
        while (sample := self._alive.try_recv()) is not None:
            busy = True
            key = str(sample.key_expr)
            try:
                role, worker = self.keys.parse_alive(key)
            except ValueError as err:
                self._reject(RejectReason.BAD_KEY, key, str(err))
                continue
            if role == "learner":
                continue
            if sample.kind == zenoh.SampleKind.PUT:
                self.workers[worker] = role
                self._emit("event", what="worker_joined", worker=worker, role=role)
                log.info("worker %s (%s) joined", worker, role)
            else:
                self.workers.pop(worker, None)
                self.schedule.worker_left(worker)
                self._emit("event", what="worker_left", worker=worker, role=role)
                log.info("worker %s (%s) left", worker, role)
        return busy

    def _take_stats(self) -> None:
        while (sample := self._stats.try_recv()) is not None:
            try:  # validated and counted like all input; the values are for other readers
                decode(sample.payload.to_bytes(), StatsMsg)
            except DecodeError as err:
                self._reject(err.reason, str(sample.key_expr), str(err))

    def _assign_eval(self) -> None:
        eval_workers = sorted(w for w, role in self.workers.items() if role == "sim")
        assigned = self.schedule.assign(eval_workers, self.clock())
        if assigned is None:
            return
        request = _eval_request(*assigned)
        self.session.put(self.keys.eval_request(request.worker_id), encode(request), **RELIABLE)
        log.info(
            "test trial %d (policy %d) sent to %s",
            request.eval_id,
            request.policy_version,
            request.worker_id,
        )

    def _take_eval_results(self) -> bool:
        busy = False
        while (sample := self._eval_results.try_recv()) is not None:
            busy = True
            key = str(sample.key_expr)
            try:
                msg = decode(sample.payload.to_bytes(), EvalResultMsg)
                validate_key(self.keys, key, "eval/result", msg.worker_id)
                outstanding = self.schedule.outstanding
                if outstanding is None:
                    raise DecodeError(RejectReason.INVALID, f"no test trial {msg.eval_id} is out")
                validate_eval_result(msg, _eval_request(*outstanding))
            except DecodeError as err:
                self._reject(err.reason, key, str(err))
                continue
            trial = self.schedule.complete()
            self._pinned.pop(trial.policy_version, None)
            self._emit(
                "eval",
                eval_id=trial.eval_id,
                episodes=trial.episodes,
                policy_version=trial.policy_version,
                worker=msg.worker_id,
                mean_return=float(np.mean(msg.returns)),
                success_rate=float(np.mean(msg.successes)),
                returns=list(msg.returns),
            )
        return busy

    def _emit(self, kind: Kind, **fields: Any) -> dict[str, Any]:
        """A metrics.jsonl line, also handed to every observer (e.g. the Rerun recorder)."""
        record = self.metrics.write(kind, **fields)
        for observer in self.observers:
            observer.on_record(record, self)
        return record

    def _reject(self, reason: RejectReason | str, where: str, detail: str) -> None:
        reason = str(getattr(reason, "value", reason))
        if self.rejects.reject(reason, where, detail):
            self._emit(
                "event",
                what="rejected",
                reason=reason,
                where=where,
                detail=detail[:200],
                count=self.rejects.counts[reason],
            )

    # ---- checkpoints and resume ------------------------------------------------------------

    def checkpoint(self) -> None:
        """Atomically save everything but the replay frames (those are in the episode log)."""
        state = {
            "core": self.core.state_dict(),
            "stored_episodes": self.stored_episodes,
            "schedule": self.schedule.state_dict(),
            "pinned": dict(self._pinned),
            "seqs": self.seqs.state_dict(),
        }
        path = save_checkpoint(self.run_dir / "checkpoints", state)
        self._emit(
            "event",
            what="checkpoint",
            path=str(path),
            episodes=self.stored_episodes,
            updates=self.core.updates,
        )

    def _resume(self) -> None:
        """Checkpoint + episode log → the state of the run when it stopped (nothing acked is lost).

        Records up to the checkpoint are re-inserted as logged; records after it are scored again
        (to advance the ITM and predictors) but inserted with their logged rewards, so the replay
        always equals the log.
        """
        ckpt = load_checkpoint(self.run_dir / "checkpoints")
        n_ckpt = 0 if ckpt is None else int(ckpt["stored_episodes"])
        log_file = EpisodeLog(self.run_dir)
        for index, record in enumerate(log_file):
            if index == n_ckpt and ckpt is not None:
                self._load_checkpoint_state(ckpt)
            scored = scored_from_record(record)
            if index >= n_ckpt:
                self.core.score(scored.episode)
            self.core.store(scored)
            self.seqs.mark(record.episode.worker_id, record.episode.seq)
            self.stored_episodes = index + 1
            if index >= n_ckpt:  # due again, on the policy resumed here (no update runs now)
                self._schedule_trial(self.stored_episodes)
        log_file.close()
        if ckpt is not None and self.stored_episodes == n_ckpt:
            self._load_checkpoint_state(ckpt)
        if ckpt is not None and self.stored_episodes < n_ckpt:
            raise RuntimeError(
                f"the checkpoint counts {n_ckpt} episodes but the log holds only "
                f"{self.stored_episodes}: the run directory is damaged"
            )
        self._emit(
            "event",
            what="resumed",
            episodes=self.stored_episodes,
            updates=self.core.updates,
            from_checkpoint=ckpt is not None,
        )
        log.info("resumed at %d episodes, %d updates", self.stored_episodes, self.core.updates)

    def _load_checkpoint_state(self, ckpt: dict) -> None:
        self.core.load_state_dict(ckpt["core"])
        self.schedule.load_state_dict(ckpt["schedule"])
        self._pinned = dict(ckpt["pinned"])


def _holds(msgs: Sequence[EpisodeMsg], msg: EpisodeMsg) -> bool:
    """Whether ``msgs`` has the episode (worker id, seq) of ``msg``."""
    return any(m.worker_id == msg.worker_id and m.seq == msg.seq for m in msgs)


def _eval_request(trial: EvalTrial, worker: str) -> EvalRequestMsg:
    return EvalRequestMsg(
        eval_id=trial.eval_id,
        worker_id=worker,
        policy_version=trial.policy_version,
        targets=list(trial.targets),
    )


def episode_of(msg: EpisodeMsg) -> Episode:
    """The episode a (validated) message carries, in writable arrays: the message's arrays are
    read-only views of its bytes, and torch wants writable ones."""
    return Episode(
        msg.obs.to_numpy().copy(),
        msg.actions.to_numpy().copy(),
        msg.rewards.to_numpy().copy(),
        bool(msg.terminated),
        bool(msg.success),
        msg.policy_version,
    )


def scored_from_record(record: LoggedEpisode) -> ScoredEpisode:
    """The episode of a log record with the rewards it was stored with (resume, analysis)."""
    episode = episode_of(record.episode)
    return ScoredEpisode(episode, record.rewards_int.to_numpy(), record.rewards_total.to_numpy())
