"""Samples-per-insert limiter: update schedules of the paper and back-pressure on inserts."""

from __future__ import annotations

import pytest

from icac.agent.config import RateLimiterConfig
from icac.agent.rate_limiter import RateLimiter


def _updates_per_episode(limiter: RateLimiter, lengths: list[int]) -> list[int]:
    """Insert whole episodes of these lengths; after each, let the learner update while it may."""
    counts, size = [], 0
    for steps in lengths:
        assert limiter.can_insert(steps)
        limiter.record_insert(steps)
        size += steps
        done = 0
        while limiter.can_update(size):
            limiter.record_update()
            done += 1
        counts.append(done)
    return counts


def test_ratio_point_one_is_one_update_per_ten_step_episode() -> None:
    limiter = RateLimiter(updates_per_transition=0.1, min_size=10, max_owed_updates=16)
    assert _updates_per_episode(limiter, [10] * 200) == [1] * 200
    assert limiter.updates == 200 and limiter.owed == pytest.approx(0.0)


def test_ratio_one_is_one_update_per_transition() -> None:
    limiter = RateLimiter(updates_per_transition=1.0, min_size=1, max_owed_updates=16)
    assert _updates_per_episode(limiter, [1] * 50) == [1] * 50
    limiter = RateLimiter(updates_per_transition=1.0, min_size=1, max_owed_updates=16)
    assert _updates_per_episode(limiter, [10] * 5) == [10] * 5


def test_one_update_per_episode_whatever_its_length() -> None:
    """Sec. 3.2.1's "training at the end of each episode": a 1-step success earns as much
    training as a 10-step miss (0.1 per transition would give it a tenth)."""
    limiter = RateLimiter(0.0, min_size=1, max_owed_updates=16, updates_per_episode=1.0)
    lengths = [10, 1, 3, 1, 10, 2]
    counts = _updates_per_episode(limiter, lengths)
    assert counts == [1] * len(lengths)
    assert (limiter.inserts, limiter.episodes, limiter.updates) == (27, 6, 6)


def test_both_ratios_add_up() -> None:
    limiter = RateLimiter(0.5, min_size=1, max_owed_updates=16, updates_per_episode=2.0)
    limiter.record_insert(4)
    assert limiter.owed == pytest.approx(4.0)  # 4 · 0.5 + 1 · 2
    assert limiter.can_insert(8) and not limiter.can_insert(21)  # 4 + 8·0.5 + 2 = 10; 4 + 12.5


def test_no_update_before_min_size() -> None:
    limiter = RateLimiter(updates_per_transition=0.1, min_size=64, max_owed_updates=16)
    # Episodes 1-6 (60 transitions) are below min_size; the 7th makes the 7 owed updates due.
    assert _updates_per_episode(limiter, [10] * 8) == [0] * 6 + [7, 1]


def test_inserts_refused_while_the_learner_is_behind() -> None:
    limiter = RateLimiter(updates_per_transition=1.0, min_size=4, max_owed_updates=8)
    assert limiter.can_insert(4)  # before min_size everything goes in
    limiter.record_insert(4)
    assert limiter.owed == 4.0
    assert limiter.can_insert(4) and not limiter.can_insert(5)  # 4 + 5 > 8 owed
    limiter.record_insert(4)
    assert not limiter.can_insert(1)
    assert limiter.can_update(replay_size=8)
    limiter.record_update(3)
    assert limiter.can_insert(3) and not limiter.can_insert(4)


def test_long_episode_cannot_deadlock() -> None:
    limiter = RateLimiter(updates_per_transition=1.0, min_size=4, max_owed_updates=8)
    limiter.record_insert(10)
    limiter.record_update(10)
    assert limiter.owed == 0.0
    assert limiter.can_insert(50)  # nothing owed: the learner cannot catch up, so no wait
    limiter.record_insert(50)
    assert not limiter.can_insert(1)


def test_from_config_and_state_round_trip() -> None:
    cfg = RateLimiterConfig(updates_per_transition=0.1, updates_per_episode=0.0)
    limiter = RateLimiter.from_config(cfg)
    assert (limiter.updates_per_transition, limiter.min_size, limiter.max_owed_updates) == (
        0.1,
        64,
        1.0,
    )
    limiter.record_insert(100)
    limiter.record_update(3)
    restored = RateLimiter.from_config(cfg)
    restored.load_state_dict(limiter.state_dict())
    assert restored.owed == pytest.approx(7.0)
    assert restored.can_update(100) and not restored.can_insert(10)  # 7 owed, 1 allowed
    with pytest.raises(ValueError):
        restored.load_state_dict({"inserts": -1, "updates": 0})
    with pytest.raises(ValueError):
        RateLimiter(0.0, 1, 1.0)  # neither ratio > 0: the learner would never train
    with pytest.raises(ValueError):
        RateLimiter(0.1, 1, 1.0, updates_per_episode=-1.0)


def test_episodes_survive_a_state_round_trip_and_old_states_load() -> None:
    limiter = RateLimiter(0.0, min_size=1, max_owed_updates=16, updates_per_episode=1.0)
    for steps in (10, 2, 1):
        limiter.record_insert(steps)
    limiter.record_update()
    restored = RateLimiter(0.0, min_size=1, max_owed_updates=16, updates_per_episode=1.0)
    restored.load_state_dict(limiter.state_dict())
    assert (restored.episodes, restored.owed) == (3, pytest.approx(2.0))
    restored.load_state_dict({"inserts": 13, "updates": 1})  # saved before episodes counted
    assert restored.episodes == 0


def test_an_older_config_keeps_its_ratio() -> None:
    """config.json of a run started before updates_per_episode existed: resuming it must not
    add the new default of one update per episode."""
    old = RateLimiterConfig.model_validate({"updates_per_transition": 0.1, "min_size": 64})
    assert (old.updates_per_transition, old.updates_per_episode) == (0.1, 0.0)
    both = RateLimiterConfig.model_validate_json(RateLimiterConfig().model_dump_json())
    assert (both.updates_per_transition, both.updates_per_episode) == (0.0, 1.0)


def test_config_refuses_a_learner_that_never_trains() -> None:
    with pytest.raises(ValueError, match="never train"):
        RateLimiterConfig(updates_per_episode=0.0)  # the default per transition is 0
    limiter = RateLimiter.from_config(RateLimiterConfig())  # the reach experiment's ratio
    assert (limiter.updates_per_transition, limiter.updates_per_episode) == (0.0, 1.0)
