"""analysis/target_success.py: per held-out target success from the test trials' returns."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
from conftest import write_run_dir


@pytest.fixture(scope="module")
def sparse_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A reach sparse run dir (tiny preset's config) whose test trials hit chosen targets."""
    trials = {250: [10.0, 0.0, 10.0], 500: [10.0, 10.0, 0.0], 750: [0.0, 0.0, 10.0]}
    lines = [
        {"kind": "eval", "episodes": e, "mean_return": float(np.mean(r)), "returns": r}
        for e, r in trials.items()
    ]
    return write_run_dir(
        tmp_path_factory.mktemp("runs"), "reach-sparse-cacla-s0", lines, algo="cacla"
    )


def test_success_per_target_over_the_chosen_trials(
    load_analysis: Callable[[str], ModuleType], sparse_run: Path, capsys
) -> None:
    from icac.services.config import load_run_config

    analysis = load_analysis("target_success")
    hits = analysis.target_hits(sparse_run, load_run_config(sparse_run), 500, 750)
    assert hits.tolist() == [[True, True, False], [False, False, True]]
    assert analysis.main(["--from", "250", "--to", "500", str(sparse_run)]) == 0
    rows = [r for r in capsys.readouterr().out.splitlines() if r.startswith("| ")][1:]
    cells = [[c.strip() for c in r.strip("|").split("|")] for r in rows]
    assert [c[-2:] for c in cells[:3]] == [["1.00", "1.00"], ["0.50", "0.50"], ["0.50", "0.50"]]
    assert cells[0][1:3] == ["5.4, 23.1", "23.8"]  # held-out target 0, seen from the base
    # by direction: target 0 is 77° to the left, targets 1 and 2 within 40° of straight ahead
    assert cells[3][1:] == ["left (n = 1)", "front (n = 2)", "right (n = 0)"]
    assert cells[4] == [sparse_run.name, "1.00", "0.50", "—"]
    assert analysis.main(["--side-deg", "30", str(sparse_run)]) == 0
    rows = [r for r in capsys.readouterr().out.splitlines() if r.startswith("| ")]
    assert "right (n = 1)" in rows[-2] and rows[-1].endswith("| 0.67 | 0.33 | 0.67 |")


def test_two_runs_with_one_name_are_told_apart_by_their_parents(
    load_analysis: Callable[[str], ModuleType], sparse_run: Path, tmp_path: Path, capsys
) -> None:
    twin = tmp_path / "other" / sparse_run.name
    shutil.copytree(sparse_run, twin)
    assert load_analysis("target_success").main([str(sparse_run), str(twin)]) == 0
    head = capsys.readouterr().out.splitlines()[0]
    assert f"{sparse_run.parent.name}/{sparse_run.name}" in head and f"other/{twin.name}" in head


def test_runs_it_cannot_read_are_refused_with_the_reason(
    load_analysis: Callable[[str], ModuleType], sparse_run: Path, tmp_path: Path, capsys
) -> None:
    main = load_analysis("target_success").main
    dense = tmp_path / "dense"
    shutil.copytree(sparse_run, dense)
    cfg = json.loads((dense / "config.json").read_text())
    cfg["env"]["reward"] = "dense"
    (dense / "config.json").write_text(json.dumps(cfg))
    assert main([str(dense)]) == 2
    assert "only sparse reach" in capsys.readouterr().err
    assert main([str(sparse_run), str(dense)]) == 2
    assert "different envs" in capsys.readouterr().err
    old = tmp_path / "old"
    shutil.copytree(sparse_run, old)
    (old / "metrics.jsonl").write_text(json.dumps({"kind": "eval", "episodes": 250}) + "\n")
    assert main([str(old)]) == 2
    assert "no per-target returns" in capsys.readouterr().err
    assert main(["--from", "5000", str(sparse_run)]) == 2
    assert "no test trial from 5000" in capsys.readouterr().err
