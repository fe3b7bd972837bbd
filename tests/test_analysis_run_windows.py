"""analysis/run_windows.py: each run's test trials, map size and r_int window by window."""

from __future__ import annotations

import gzip
import json
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import pytest
from conftest import write_run_dir

from icac.services.config import ConfigError


def make_run(root: Path, name: str, algo: str, trials: dict[int, float], n: int) -> Path:
    """A run dir of ``n`` training episodes (r_int 0.5 a step, 4 steps, every other one a
    success, the map one node bigger every 10) and the given test trials."""
    lines = [
        {"kind": "episode", "episodes": e, "return_ext": 0.0, "return_int": 2.0, "length": 4}
        | {"success": e % 2 == 0}
        | ({"itm_nodes": 2 + e // 10} if algo == "icac" else {})
        for e in range(1, n + 1)
    ]
    lines += [{"kind": "eval", "episodes": e, "mean_return": r} for e, r in trials.items()]
    return write_run_dir(root, name, lines, algo=algo, seed=1)


@pytest.fixture
def run_windows(load_analysis: Callable[[str], ModuleType]) -> ModuleType:
    return load_analysis("run_windows")


def test_a_row_per_run_with_each_window_s_mean_and_count(run_windows, tmp_path, capsys) -> None:
    icac = make_run(tmp_path, "icac", "icac", {10: 2.0, 20: 8.0, 30: 9.0, 40: 7.0}, n=40)
    cacla = make_run(tmp_path, "cacla", "cacla", {10: 8.5, 20: 6.0}, n=20)
    argv = ["--windows", "0-10,20-40", "--last", "10", str(icac), str(cacla)]
    assert run_windows.main(argv) == 0
    out = capsys.readouterr().out
    assert "| icac | 40 | 2.00 (0/1) | 8.00 (2/3) | 3, 6 | 0.50 | 50% |" in out
    assert "| cacla | 20 | 8.50 (1/1) | 6.00 (0/1) | — | — | 50% |" in out  # no map, no r_int


def test_a_window_the_run_did_not_reach_shows_a_dash(run_windows, tmp_path, capsys) -> None:
    run = make_run(tmp_path, "short", "icac", {10: 2.0}, n=10)
    (run / "metrics.jsonl.gz").write_bytes(gzip.compress((run / "metrics.jsonl").read_bytes()))
    (run / "metrics.jsonl").unlink()  # an archived run reads the same
    assert run_windows.main(["--windows", "0-10,20-40", "--threshold", "1", str(run)]) == 0
    assert "| short | 10 | 2.00 (1/1) | — | 3 |" in capsys.readouterr().out


def test_what_the_lines_lack_shows_a_dash(run_windows, tmp_path, capsys) -> None:
    run = make_run(tmp_path, "old", "icac", {10: 2.0}, n=10)
    lines = (run / "metrics.jsonl").read_text().splitlines()
    bare = [json.dumps({k: v for k, v in json.loads(x).items() if k != "success"}) for x in lines]
    (run / "metrics.jsonl").write_text("\n".join(bare) + "\n")  # a log without success
    assert run_windows.main(["--windows", "0-10", str(run)]) == 0
    assert "| old | 10 | 2.00 (0/1) | 3 | 0.50 | — |" in capsys.readouterr().out


@pytest.mark.parametrize("text", ["1000", "a-b", "2000-1000", "-5-10"])
def test_a_bad_window_is_refused_with_its_text(run_windows, text: str) -> None:
    with pytest.raises(ConfigError, match="window"):
        run_windows.parse_windows(text)


def test_a_missing_run_dir_exits_2_with_the_reason(run_windows, tmp_path, capsys) -> None:
    assert run_windows.main([str(tmp_path / "nothing")]) == 2
    assert "config.json" in capsys.readouterr().err
