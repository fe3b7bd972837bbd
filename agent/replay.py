"""Proportional prioritized experience replay (Schaul et al. 2016) with every frame stored once.

`PrioritizedSampler` keeps the priorities (sum tree and min tree over p_i^α) and knows nothing of
frames; `ReplayBuffer` keeps one uint8 frame ring and maps transitions onto it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class PrioritizedSampler:
    """Index-level proportional PER: P(i) = p_i^α / Σ_k p_k^α, p_i = |δ_i| + ε (Sec. 3.1).

    Items live in `capacity` slots filled in ring order. Leaf i of both trees holds p_i^α (0 and
    +inf for a slot that cannot be sampled); inner nodes hold the sum and the min of their children
    and are always recomputed from them, so no rounding drift accumulates.
    """

    def __init__(self, capacity: int, alpha: float = 0.6, eps: float = 1e-6) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        if alpha < 0.0 or eps <= 0.0:
            raise ValueError(f"need alpha >= 0 and eps > 0, got alpha={alpha}, eps={eps}")
        self.capacity = capacity
        self.alpha = alpha
        self.eps = eps
        self._leaves = 1 << (capacity - 1).bit_length()  # power of two >= capacity
        self._sum = np.zeros(2 * self._leaves, dtype=np.float64)  # root at index 1
        self._min = np.full(2 * self._leaves, np.inf, dtype=np.float64)
        self._active = np.zeros(capacity, dtype=bool)
        self._next = 0  # ring write position
        self._max_priority = 1.0  # largest raw p seen so far; new items get it

    def __len__(self) -> int:
        """Number of sampleable items (N of the IS weights)."""
        return int(np.count_nonzero(self._active))

    @property
    def nbytes(self) -> int:
        """Bytes of the preallocated arrays."""
        return self._sum.nbytes + self._min.nbytes + self._active.nbytes

    def add(self, n: int) -> np.ndarray:
        """Take the next `n` slots in ring order (wrapping), each at the max priority so far."""
        if not 1 <= n <= self.capacity:
            raise ValueError(f"can add 1..{self.capacity} items at once, got {n}")
        slots = (self._next + np.arange(n, dtype=np.int64)) % self.capacity
        self._next = int((self._next + n) % self.capacity)
        self._active[slots] = True
        self._set_leaves(slots, np.full(n, self._max_priority**self.alpha))
        return slots

    def disable(self, indices: np.ndarray) -> None:
        """Give slots priority 0: never sampled, not counted in N, not part of the min."""
        indices = self._check_indices(indices)
        self._active[indices] = False
        self._set_leaves(indices, np.zeros(len(indices)))

    def update(self, indices: np.ndarray, td_errors: np.ndarray) -> None:
        """p = |δ| + ε for sampled items; slots disabled since they were sampled stay disabled."""
        indices = self._check_indices(indices)
        td_errors = np.asarray(td_errors, dtype=np.float64).reshape(-1)
        if td_errors.shape != indices.shape:
            raise ValueError(f"{len(indices)} indices but {td_errors.size} TD errors")
        if not np.all(np.isfinite(td_errors)):
            raise ValueError("TD errors must be finite")
        keep = self._active[indices]
        priorities = np.abs(td_errors[keep]) + self.eps
        if priorities.size:
            self._max_priority = max(self._max_priority, float(priorities.max()))
            self._set_leaves(indices[keep], priorities**self.alpha)

    def sample(
        self, batch_size: int, beta: float, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        """Stratified proportional sampling: one draw from each of `batch_size` equal segments.

        Returns (indices int64, IS weights float32) with w_i = (N·P(i))^−β / (N·P_min)^−β
        = (p_i^α / p_min^α)^−β, so the largest possible weight in the buffer is 1.
        """
        if len(self) == 0:
            raise ValueError("cannot sample from an empty replay")
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        total = self._sum[1]
        targets = (np.arange(batch_size) + rng.random(batch_size)) * (total / batch_size)
        nodes = np.ones(batch_size, dtype=np.int64)
        while nodes[0] < self._leaves:
            left = 2 * nodes
            left_sum = self._sum[left]
            # Go right when the target is past the left mass, unless rounding would land on zeros.
            right = (targets >= left_sum) & (self._sum[left + 1] > 0.0)
            targets = np.where(right, targets - left_sum, targets)
            nodes = np.where(right, left + 1, left)
        indices = nodes - self._leaves
        weights = (self._sum[nodes] / self._min[1]) ** (-beta)
        return indices, weights.astype(np.float32)

    def state_dict(self) -> dict:
        """Priorities and ring bookkeeping as numpy arrays and scalars."""
        return {
            "capacity": self.capacity,
            "alpha": self.alpha,
            "eps": self.eps,
            "leaves": self._sum[self._leaves : self._leaves + self.capacity].copy(),
            "active": self._active.copy(),
            "next": self._next,
            "max_priority": self._max_priority,
        }

    def load_state_dict(self, d: dict) -> None:
        """Restore a `state_dict` taken from a sampler with the same capacity, α and ε."""
        for key in ("capacity", "alpha", "eps"):
            if d[key] != getattr(self, key):
                raise ValueError(f"state has {key}={d[key]}, this sampler {getattr(self, key)}")
        leaves = np.asarray(d["leaves"], dtype=np.float64)
        active = np.asarray(d["active"], dtype=bool)
        if leaves.shape != (self.capacity,) or active.shape != (self.capacity,):
            raise ValueError(f"state arrays must have shape ({self.capacity},)")
        if np.any(leaves[active] <= 0.0) or np.any(leaves[~active] != 0.0):
            raise ValueError("state priorities must be > 0 exactly on the active slots")
        if not 0 <= int(d["next"]) < self.capacity:
            raise ValueError(f"state write position {d['next']} outside [0, {self.capacity})")
        self._active = active.copy()
        self._next = int(d["next"])
        self._max_priority = float(d["max_priority"])
        self._sum[:] = 0.0
        self._min[:] = np.inf
        self._set_leaves(np.arange(self.capacity, dtype=np.int64), leaves)

    def _check_indices(self, indices: np.ndarray) -> np.ndarray:
        indices = np.asarray(indices).reshape(-1)
        if indices.size and not np.issubdtype(indices.dtype, np.integer):
            raise ValueError(f"indices must be integers, got {indices.dtype}")
        indices = indices.astype(np.int64)
        if np.any((indices < 0) | (indices >= self.capacity)):
            raise ValueError(f"indices must lie in [0, {self.capacity})")
        return indices

    def _set_leaves(self, slots: np.ndarray, values: np.ndarray) -> None:
        """Write p^α at `slots` (0 = disabled) and recompute the ancestors level by level."""
        nodes = slots + self._leaves
        self._sum[nodes] = values
        self._min[nodes] = np.where(values > 0.0, values, np.inf)
        while nodes.size and nodes[0] > 1:
            nodes = np.unique(nodes // 2)
            self._sum[nodes] = self._sum[2 * nodes] + self._sum[2 * nodes + 1]
            self._min[nodes] = np.minimum(self._min[2 * nodes], self._min[2 * nodes + 1])


@dataclass(frozen=True, eq=False)
class Batch:
    """A minibatch of transitions; dones is 1.0 on terminal transitions (no bootstrap)."""

    indices: np.ndarray  # int64 [B], for update_priorities
    weights: np.ndarray  # float32 [B], IS weights
    obs: np.ndarray  # uint8 [B, H, W, C]
    actions: np.ndarray  # float32 [B, A]
    rewards: np.ndarray  # float32 [B]
    next_obs: np.ndarray  # uint8 [B, H, W, C]
    dones: np.ndarray  # float32 [B]
    bonuses: np.ndarray | None = None  # float32 [B], Eq. 11's r_int term inside rewards (None: 0)
    uniform: np.ndarray | None = None  # bool [B], the action was a start step's (None: none was)


class ReplayBuffer:
    """A ring of `capacity` uint8 frames in which every frame is stored once.

    An episode of T transitions (T + 1 frames) takes T + 1 consecutive ring slots. Slot i holds
    frame s_t and its transition (a_t, r_t, done_t), whose next frame s_{t+1} is slot
    (i + 1) % capacity; the episode's last frame has no transition, so its slot is disabled in the
    sampler.

    Why overwriting never corrupts a live transition: the write head moves through the slots in ring
    order, so it overwrites slot j only right after slot j − 1 (in the same episode or the one
    before). The only old transition whose next frame lives in slot j is the one in slot j − 1, and
    that one is already gone when j is overwritten. Every transition still in the sampler therefore
    has both of its frames intact.
    """

    def __init__(
        self,
        capacity: int,
        obs_shape: tuple[int, int, int],
        action_dim: int,
        alpha: float = 0.6,
        eps: float = 1e-6,
    ) -> None:
        if capacity < 2:
            raise ValueError(
                f"capacity must be >= 2 (one transition needs two frames), got {capacity}"
            )
        if len(obs_shape) != 3 or min(obs_shape) < 1 or action_dim < 1:
            raise ValueError(f"need obs_shape (H, W, C) > 0 and action_dim >= 1, got {obs_shape}")
        self.capacity = capacity
        self.obs_shape = tuple(int(s) for s in obs_shape)
        self.action_dim = action_dim
        self.sampler = PrioritizedSampler(capacity, alpha, eps)
        self._frames = np.zeros((capacity, *self.obs_shape), dtype=np.uint8)
        self._actions = np.zeros((capacity, action_dim), dtype=np.float32)
        self._rewards = np.zeros(capacity, dtype=np.float32)
        self._bonuses = np.zeros(capacity, dtype=np.float32)
        self._dones = np.zeros(capacity, dtype=np.float32)
        self._uniform = np.zeros(capacity, dtype=bool)

    def __len__(self) -> int:
        """Number of sampleable transitions."""
        return len(self.sampler)

    @property
    def nbytes(self) -> int:
        """Bytes of all preallocated arrays (frames, transitions and priority trees)."""
        arrays = (
            self._frames,
            self._actions,
            self._rewards,
            self._bonuses,
            self._dones,
            self._uniform,
        )
        return sum(a.nbytes for a in arrays) + self.sampler.nbytes

    def add_episode(
        self,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        terminated: bool,
        bonuses: np.ndarray | None = None,
        uniform: bool = False,
    ) -> np.ndarray:
        """Store an episode: obs uint8 [T+1, H, W, C], actions [T, A], rewards [T].

        bonuses [T] is the part of each reward that is Eq. 11's annealed r_int (zeros if None);
        `uniform` marks every transition as a start step's (its action drawn uniformly).
        done = 1 only on the last transition and only if the episode terminated (a truncated
        episode bootstraps from its last frame). Returns the T transition slots.
        """
        if bonuses is None:
            bonuses = np.zeros(len(rewards), dtype=np.float32)
        obs, actions, rewards, bonuses = self._check_episode(obs, actions, rewards, bonuses)
        slots = self.sampler.add(len(obs))
        transitions, last = slots[:-1], slots[-1:]
        self._frames[slots] = obs
        self._actions[transitions] = actions
        self._rewards[transitions] = rewards
        self._bonuses[transitions] = bonuses
        self._dones[transitions] = 0.0
        self._dones[transitions[-1]] = float(bool(terminated))
        self._uniform[transitions] = bool(uniform)
        self._actions[last] = 0.0
        self._rewards[last] = 0.0
        self._bonuses[last] = 0.0
        self._dones[last] = 0.0
        self._uniform[last] = False
        self.sampler.disable(last)
        return transitions

    def sample(self, batch_size: int, beta: float, rng: np.random.Generator) -> Batch:
        """A prioritized minibatch; next_obs is read from the slot after each transition."""
        indices, weights = self.sampler.sample(batch_size, beta, rng)
        return Batch(
            indices=indices,
            weights=weights,
            obs=self._frames[indices],
            actions=self._actions[indices],
            rewards=self._rewards[indices],
            next_obs=self._frames[(indices + 1) % self.capacity],
            dones=self._dones[indices],
            bonuses=self._bonuses[indices],
            uniform=self._uniform[indices],
        )

    def update_priorities(self, indices: np.ndarray, td_errors: np.ndarray) -> None:
        """p = |δ| + ε for the sampled transitions."""
        self.sampler.update(indices, td_errors)

    def state_dict(self) -> dict:
        """Sampler and ring bookkeeping; frames are rebuilt by re-adding the episodes in order."""
        return {
            "capacity": self.capacity,
            "obs_shape": self.obs_shape,
            "action_dim": self.action_dim,
            "sampler": self.sampler.state_dict(),
        }

    def load_state_dict(self, d: dict) -> None:
        """Restore priorities after the same episodes were re-added to this buffer in order."""
        if (d["capacity"], tuple(d["obs_shape"]), d["action_dim"]) != (
            self.capacity,
            self.obs_shape,
            self.action_dim,
        ):
            raise ValueError("state was taken from a buffer of another capacity or shape")
        self.sampler.load_state_dict(d["sampler"])

    def _check_episode(
        self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray, bonuses: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        obs, actions = np.asarray(obs), np.asarray(actions)
        rewards, bonuses = np.asarray(rewards), np.asarray(bonuses)
        if obs.dtype != np.uint8:
            raise ValueError(f"obs must be uint8, got {obs.dtype}")
        if obs.ndim != 4 or obs.shape[1:] != self.obs_shape or len(obs) < 2:
            raise ValueError(f"obs must be [T+1, *{self.obs_shape}] with T >= 1, got {obs.shape}")
        steps = len(obs) - 1
        if steps + 1 > self.capacity:
            raise ValueError(f"episode of {steps + 1} frames exceeds capacity {self.capacity}")
        if actions.shape != (steps, self.action_dim):
            raise ValueError(f"actions must be [{steps}, {self.action_dim}], got {actions.shape}")
        for name, a in (("rewards", rewards), ("bonuses", bonuses)):
            if a.shape != (steps,):
                raise ValueError(f"{name} must be [{steps}], got {a.shape}")
        for name, a in (("actions", actions), ("rewards", rewards), ("bonuses", bonuses)):
            if not np.issubdtype(a.dtype, np.floating) or not np.all(np.isfinite(a)):
                raise ValueError(f"{name} must be finite floats, got dtype {a.dtype}")
        f32 = np.float32
        return obs, actions.astype(f32), rewards.astype(f32), bonuses.astype(f32)


def beta_schedule(beta0: float, updates: int, horizon: int) -> float:
    """IS exponent β: linear from beta0 to 1.0 over `horizon` updates, then 1.0."""
    if horizon < 1 or updates < 0:
        raise ValueError(f"need horizon >= 1 and updates >= 0, got {horizon}, {updates}")
    return min(1.0, beta0 + (1.0 - beta0) * updates / horizon)
