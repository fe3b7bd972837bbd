"""analysis/averaged_policy.py: Polyak averages tested beside a run that they leave untouched."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from icac.agent.policy import PolicySnapshot


def test_averages_are_tested_beside_the_run_they_leave_untouched(
    load_analysis: Callable[[str], ModuleType], tmp_path: Path, capsys
) -> None:
    overrides = tmp_path / "overrides.json"
    trains = {"agent": {"rate": {"min_size": 40}}}  # from the 4th episode
    overrides.write_text(json.dumps({**trains, "schedule": {"eval_every": 3, "eval_episodes": 2}}))
    argv = ["--algo", "cacla", "--reward", "dense", "--seed", "1", "--preset", "tiny"]
    argv += ["--episodes", "6", "--config", str(overrides)]
    out = tmp_path / "averaged.json"
    main = load_analysis("averaged_policy").main
    assert main([*argv, "--tau", "1", "--tau", "0.3", "--out", str(out)]) == 0
    assert capsys.readouterr().out.count("test trial at") == 2
    result = json.loads(out.read_text())
    assert result["taus"] == [1.0, 0.3]
    run = tmp_path / "run"
    assert load_analysis("in_process").main([*argv, "--out", str(run)]) == 0
    lines = [json.loads(x) for x in (run / "metrics.jsonl").read_text().splitlines()]
    evals = [x["returns"] for x in lines if x["kind"] == "eval"]
    assert [t["policy"] for t in result["trials"]] == evals  # training untouched
    assert [t["averages"][0] for t in result["trials"]] == evals  # τ = 1: the policy itself
    assert [t["averages"][1] for t in result["trials"]] != evals  # τ = 0.3 lags it
    assert main([*argv, "--tau", "0", "--out", str(out)]) == 2
    assert "tau must be in (0, 1]" in capsys.readouterr().err


def test_policy_average_moves_by_tau(load_analysis: Callable[[str], ModuleType]) -> None:
    average = load_analysis("averaged_policy").PolicyAverage(0.25)
    snap = PolicySnapshot(0, "fp", "cacla", {"w": np.zeros(2, np.float32)})
    with pytest.raises(ValueError, match="no snapshot"):
        average.snapshot(1)
    average.update(snap)
    average.update(PolicySnapshot(1, "fp", "cacla", {"w": np.full(2, 4.0, np.float32)}))
    got = average.snapshot(7)
    assert got.version == 7 and got.tensors["w"].dtype == np.float32 and got.algo == "cacla"
    np.testing.assert_array_equal(got.tensors["w"], [1.0, 1.0])
