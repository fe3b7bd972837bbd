"""Samples-per-insert rate limiter (Reverb's SampleToInsertRatio with MinSize).

The learner owes `updates_per_transition` updates for every transition inserted and
`updates_per_episode` for every episode. It may update while it owes at least one and the replay
holds `min_size` transitions; inserts wait while the learner is more than `max_owed_updates`
behind. One update per episode is the reach experiment ("training was done at the end of each
episode", Sec. 3.2.1), whatever the episode's length; 1.0 per transition is one update per step
(Algorithm 1).
"""

from __future__ import annotations

from icac.agent.config import RateLimiterConfig

_TOLERANCE = 1e-9  # absorbs rounding in inserts·ratio (e.g. 70 · 0.1 = 7.000000000000001)


class RateLimiter:
    """Counts inserted transitions, episodes and learner updates; decides who may go next."""

    def __init__(
        self,
        updates_per_transition: float,
        min_size: int,
        max_owed_updates: float,
        updates_per_episode: float = 0.0,
    ) -> None:
        ratios = (updates_per_transition, updates_per_episode)
        if min(ratios) < 0.0 or max(ratios) <= 0.0 or min_size < 1 or max_owed_updates <= 0.0:
            raise ValueError(
                "need updates_per_transition and updates_per_episode >= 0 (one of them > 0), "
                f"min_size >= 1 and max_owed_updates > 0, got {updates_per_transition}, "
                f"{updates_per_episode}, {min_size}, {max_owed_updates}"
            )
        self.updates_per_transition = updates_per_transition
        self.updates_per_episode = updates_per_episode
        self.min_size = min_size
        self.max_owed_updates = max_owed_updates
        self.inserts = 0  # transitions
        self.episodes = 0
        self.updates = 0

    @classmethod
    def from_config(cls, cfg: RateLimiterConfig) -> RateLimiter:
        return cls(
            cfg.updates_per_transition, cfg.min_size, cfg.max_owed_updates, cfg.updates_per_episode
        )

    @property
    def owed(self) -> float:
        """Updates the learner owes: transitions · ratio + episodes · ratio − updates."""
        earned = self.inserts * self.updates_per_transition
        return earned + self.episodes * self.updates_per_episode - self.updates

    def record_insert(self, n: int) -> None:
        """One episode of n transitions went into the replay."""
        if n < 0:
            raise ValueError(f"cannot insert {n} transitions")
        self.inserts += n
        self.episodes += 1

    def record_update(self, n: int = 1) -> None:
        if n < 0:
            raise ValueError(f"cannot record {n} updates")
        self.updates += n

    def can_update(self, replay_size: int) -> bool:
        """The replay is warm and at least one whole update is owed."""
        return replay_size >= self.min_size and self.owed >= 1.0 - _TOLERANCE

    def can_insert(self, n: int) -> bool:
        """Insert an episode of n transitions unless the learner would then be over
        max_owed_updates behind.

        Always allowed before min_size transitions have arrived, and whenever less than one update
        is owed (the learner could not catch up, so waiting would deadlock an episode longer than
        max_owed_updates / ratio).
        """
        if self.inserts < self.min_size or self.owed < 1.0 - _TOLERANCE:
            return True
        due = n * self.updates_per_transition + self.updates_per_episode
        return self.owed + due <= self.max_owed_updates + _TOLERANCE

    def state_dict(self) -> dict:
        return {"inserts": self.inserts, "episodes": self.episodes, "updates": self.updates}

    def load_state_dict(self, d: dict) -> None:
        """Restore the counters; a state saved before episodes were counted has none."""
        inserts, episodes, updates = int(d["inserts"]), int(d.get("episodes", 0)), int(d["updates"])
        if min(inserts, episodes, updates) < 0:
            raise ValueError(
                f"rate limiter counters must be >= 0, got {inserts}, {episodes}, {updates}"
            )
        self.inserts, self.episodes, self.updates = inserts, episodes, updates
