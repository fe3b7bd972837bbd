"""The learner's algorithm core, without I/O: score and store episodes, train, snapshot the policy.

`score` (φ, ITM + predictors → r_int, Eq. 11 → r; Alg. 1 lines 9–11) and `store` (replay and rate
limiter insert; line 12) are separate so a service can log the scored episode durably between the
two; resuming rebuilds the replay by `store`-ing the logged episodes in order and then calling
`load_state_dict` (which restores priorities, limiter counts and everything else).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from icac.agent.augment import check_action_signs, mirror_batch
from icac.agent.cacla import CaclaLearner
from icac.agent.config import AgentConfig
from icac.agent.ddpg import DDPGLearner
from icac.agent.episode import Episode
from icac.agent.exploration import in_start_steps
from icac.agent.intrinsic import IntrinsicMotivation
from icac.agent.policy import PolicySnapshot, fingerprint, snapshot_of
from icac.agent.rate_limiter import RateLimiter
from icac.agent.replay import ReplayBuffer, beta_schedule


@dataclass(frozen=True)
class ScoredEpisode:
    """An episode with its intrinsic rewards and the total rewards r that go into the replay."""

    episode: Episode
    rewards_int: np.ndarray  # f32 [T], r_int in [0, 1] (zeros for cacla and ddpg)
    rewards_total: np.ndarray  # f32 [T], r of Eq. 11 (= r_ext for cacla and ddpg)


class LearnerCore:
    """Deep ICAC, Deep CACLA or DDPG (cfg.algo) with PER replay and a samples-per-insert limiter."""

    def __init__(self, cfg: AgentConfig, obs_shape: tuple[int, int, int], action_dim: int) -> None:
        self.cfg = cfg
        self.obs_shape = tuple(obs_shape)
        self.action_dim = action_dim
        check_action_signs(cfg.augment, action_dim)
        torch.manual_seed(cfg.seed)
        self.algo: CaclaLearner | DDPGLearner = (
            DDPGLearner(cfg, self.obs_shape, action_dim)
            if cfg.algo == "ddpg"
            else CaclaLearner(cfg, self.obs_shape, action_dim)
        )
        self.intrinsic = (
            IntrinsicMotivation(cfg.intrinsic, cfg.itm, cfg.cae.phi_dim, action_dim, cfg.seed)
            if cfg.algo == "icac"
            else None
        )
        self.replay = ReplayBuffer(
            cfg.replay.capacity,
            self.obs_shape,
            action_dim,
            cfg.replay.alpha,
            cfg.replay.priority_eps,
        )
        self.limiter = RateLimiter.from_config(cfg.rate)
        self.rng = np.random.default_rng(cfg.seed)
        self.updates = 0
        self.fingerprint = fingerprint(cfg, self.obs_shape, action_dim)

    def map_size(self) -> dict[str, int]:
        """The episode lines' map field: {"itm_nodes": n} for Deep ICAC, nothing for an agent
        without a map (Deep CACLA, DDPG)."""
        return {} if self.intrinsic is None else {"itm_nodes": self.intrinsic.num_nodes}

    def score(self, episode: Episode) -> ScoredEpisode:
        """Alg. 1 lines 9–11: r_int from φ of all T+1 frames (Eq. 10), r = Eq. 11 (icac only)."""
        episode.validate(self.obs_shape, self.action_dim)
        if self.intrinsic is None:
            zeros = np.zeros(episode.length, dtype=np.float32)
            return ScoredEpisode(episode, zeros, episode.rewards.copy())
        r_int = self.intrinsic.episode_rewards(self.phi(episode.obs), episode.actions)
        r = self.intrinsic.anneal(episode.rewards, r_int)
        return ScoredEpisode(episode, r_int.astype(np.float32), r.astype(np.float32))

    def store(self, scored: ScoredEpisode) -> None:
        """Alg. 1 line 12: insert (s_t, a_t, r_t, s_t+1) into the replay; count the insert.

        r_t − r_ext,t (Eq. 11's annealed r_int) goes with it, for `optim.actor_delta`, and
        whether the episode was a start steps' one, for `optim.actor_start_steps`.
        """
        ep = scored.episode
        bonuses = scored.rewards_total - ep.rewards.astype(np.float32)
        uniform = in_start_steps(self.cfg.exploration, ep.policy_version)
        self.replay.add_episode(
            ep.obs, ep.actions, scored.rewards_total, ep.terminated, bonuses, uniform
        )
        self.limiter.record_insert(ep.length)

    def ingest(self, episode: Episode) -> ScoredEpisode:
        """`score` then `store`."""
        scored = self.score(episode)
        self.store(scored)
        return scored

    def can_insert(self, n_transitions: int) -> bool:
        """False while the limiter wants updates before more inserts (back-pressure)."""
        return self.limiter.can_insert(n_transitions)

    def can_train(self) -> bool:
        """True when the replay is large enough and an update is owed."""
        return self.limiter.can_update(len(self.replay))

    def train_step(self) -> dict[str, float]:
        """Alg. 1 lines 13–16: PER minibatch with β(updates) (mirrored where `augment` says),
        the update, new priorities |δ| + ε."""
        beta = beta_schedule(
            self.cfg.replay.beta0, self.updates, self.cfg.replay.beta_anneal_updates
        )
        batch = self.replay.sample(self.cfg.optim.batch_size, beta, self.rng)
        batch = mirror_batch(batch, self.cfg.augment, self.updates, self.rng)
        td, metrics = self.algo.update(batch)
        self.replay.update_priorities(batch.indices, td)
        self.limiter.record_update()
        self.updates += 1
        return {**metrics, "beta": beta, "updates": float(self.updates)}

    def policy_snapshot(self) -> PolicySnapshot:
        """The acting policy's weights, versioned by the number of updates so far."""
        return snapshot_of(self.algo.policy, self.updates, self.fingerprint, self.cfg.algo)

    def phi(self, obs: np.ndarray) -> np.ndarray:
        """φ [N, phi_dim] of uint8 NHWC frames with the current encoder (fp32, no gradients)."""
        return self._cacla("phi").phi(obs)

    def reconstruct(self, obs: np.ndarray) -> np.ndarray:
        """uint8 NHWC reconstructions of uint8 NHWC frames, for visualisation."""
        return self._cacla("reconstruct").reconstruct(obs)

    def state_dict(self) -> dict[str, Any]:
        """All but the replay frames: networks, optimisers, ITM, priorities, counters, RNGs.

        A deep copy: later training does not change it (optimiser states would otherwise alias).
        """
        return copy.deepcopy(
            {
                "algo": self.algo.state_dict(),
                "intrinsic": None if self.intrinsic is None else self.intrinsic.state_dict(),
                "replay": self.replay.state_dict(),
                "limiter": self.limiter.state_dict(),
                "updates": self.updates,
                "numpy_rng": self.rng.bit_generator.state,
                "torch_rng": torch.get_rng_state(),
            }
        )

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore `state_dict()`; the replay must already hold the same episodes (module doc)."""
        self.algo.load_state_dict(state["algo"])
        if self.intrinsic is not None:
            self.intrinsic.load_state_dict(state["intrinsic"])
        self.replay.load_state_dict(state["replay"])
        self.limiter.load_state_dict(state["limiter"])
        self.updates = int(state["updates"])
        self.rng.bit_generator.state = state["numpy_rng"]
        torch.set_rng_state(state["torch_rng"])

    def _cacla(self, what: str) -> CaclaLearner:
        if not isinstance(self.algo, CaclaLearner):
            raise ValueError(f"{what} needs the CAE encoder; algo {self.cfg.algo!r} has none")
        return self.algo
