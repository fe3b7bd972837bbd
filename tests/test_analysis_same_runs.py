"""analysis/same_runs.py: whether two run directories hold the same run, float for float."""

from __future__ import annotations

from collections.abc import Callable
from types import ModuleType

import pytest
from conftest import write_run_dir


def lines(n: int, length_key: str, r_int: float = 0.25) -> list[dict]:
    """``n`` episode lines (their length under ``length_key``) and a test trial every 5."""
    eps = [
        {"kind": "episode", "episodes": e, "return_ext": 10.0 * (e % 2), "return_int": r_int * e}
        | {length_key: 3 + e % 4, "success": e % 2 == 1, "itm_nodes": 2 + e // 4}
        for e in range(1, n + 1)
    ]
    trials = [
        {"kind": "eval", "episodes": e, "returns": [0.0, 10.0, float(e)]}
        for e in range(5, n + 1, 5)
    ]
    return eps + trials


@pytest.fixture
def same_runs(load_analysis: Callable[[str], ModuleType]) -> ModuleType:
    return load_analysis("same_runs")


def test_an_in_process_run_and_the_learner_s_log_of_it_match(same_runs, tmp_path, capsys) -> None:
    a = write_run_dir(tmp_path, "in-process", lines(20, "length"))
    b = write_run_dir(tmp_path, "system", lines(12, "steps"))  # stopped earlier; "steps"
    assert same_runs.main([str(a), str(b)]) == 0
    out = capsys.readouterr().out
    assert "training episodes: 12 of 12 shared the same" in out
    assert "test trials: 2 of 2 shared the same" in out


def test_one_bit_of_r_int_or_one_target_s_return_is_a_difference(
    same_runs, tmp_path, capsys
) -> None:
    a = write_run_dir(tmp_path, "a", lines(10, "length"))
    changed = lines(10, "steps", r_int=0.25 + 1e-12)
    changed[-1]["returns"][0] = 10.0  # the second test trial's first target
    b = write_run_dir(tmp_path, "b", changed)
    assert same_runs.main([str(a), str(b)]) == 1
    out = capsys.readouterr().out
    assert "training episodes: 0 of 10 shared the same" in out
    assert "test trials: 1 of 2 shared the same" in out
    assert "at 1 episodes: return_int 0.25 ≠ 0.250000000001" in out


def test_runs_with_nothing_to_compare_are_bad_input(same_runs, tmp_path, capsys) -> None:
    a = write_run_dir(tmp_path, "a", lines(5, "length"))
    b = write_run_dir(tmp_path, "b", [])
    assert same_runs.main([str(a), str(b)]) == 2
    assert "share no training episode" in capsys.readouterr().err
    assert same_runs.main([str(a), str(tmp_path / "missing")]) == 2
    assert "has no metrics.jsonl" in capsys.readouterr().err


def test_to_compares_the_episodes_before_a_resume_only(same_runs, tmp_path, capsys) -> None:
    a = write_run_dir(tmp_path, "a", lines(20, "length"))
    resumed = lines(20, "steps")
    for rec in (r for r in resumed if r["episodes"] > 12):  # past the resume: another stream
        if rec["kind"] == "episode":
            rec["return_ext"] = 1.0
        else:
            rec["returns"] = [1.0, 1.0, 1.0]
    b = write_run_dir(tmp_path, "b", resumed)
    assert same_runs.main([str(a), str(b)]) == 1
    assert "at 13 episodes: return_ext 10.0 ≠ 1.0" in capsys.readouterr().out
    assert same_runs.main(["--to", "12", str(a), str(b)]) == 0
    out = capsys.readouterr().out
    assert "training episodes: 12 of 12 shared the same" in out
    assert "test trials: 2 of 2 shared the same" in out
    with pytest.raises(SystemExit):
        same_runs.main(["--to", "0", str(a), str(b)])
    assert "--to must be a number of episodes" in capsys.readouterr().err
