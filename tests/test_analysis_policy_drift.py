"""analysis/policy_drift.py: how far the policy mean moves in L updates."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import pytest


def test_the_drift_is_positive_and_grows_with_the_lag(
    load_analysis: Callable[[str], ModuleType], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    drift = load_analysis("policy_drift")
    overrides = tmp_path / "overrides.json"
    overrides.write_text(json.dumps({"agent": {"rate": {"min_size": 1}}}))
    argv = ["--preset", "tiny", "--seed", "2", "--episodes", "12", "--config", str(overrides)]
    cfg = drift.config_from(drift.parser().parse_args(argv), 12)
    rows, sigma = drift.measure_drift(cfg, [1, 3])
    assert sigma.shape == (3,) and (sigma > 0).all()
    by_lag = {lag: [d for _, lg, d in rows if lg == lag] for lag in (1, 3)}
    assert len(by_lag[1]) == len(by_lag[3]) > 0  # every episode from update 3 on, both lags
    assert all(d > 0 for d in by_lag[1])  # each update moves the mean
    assert sum(by_lag[3]) > sum(by_lag[1])  # three updates move it farther than one
    assert drift.main([*argv, "--lags", "1", "3", "--bins", "1000"]) == 0
    out = capsys.readouterr().out
    assert "exploration σ" in out and "updates 0-1000  lag 3:" in out
    assert drift.main([*argv, "--lags", "0"]) == 2
    assert "--lags must be 1 or more" in capsys.readouterr().err
