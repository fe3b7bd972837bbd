"""docs/results/sets: every listed run dir exists, and each pair of files holds the same seeds."""

from __future__ import annotations

from pathlib import Path

import pytest

from icac.services.config import load_run_config
from icac.services.list_file_parser import ListFileParser

ROOT = Path(__file__).resolve().parent.parent
SETS = sorted((ROOT / "docs" / "results" / "sets").glob("*.txt"))
ICAC_SETS = [p for p in SETS if p.stem.endswith("_icac")]


def listed(path: Path) -> list[Path]:
    parser = ListFileParser()
    parser.add_argument("runs", nargs="*")
    return [ROOT / r for r in parser.parse_args([f"@{path}"]).runs]


def seeds(path: Path) -> list[int]:
    return [load_run_config(run).agent.seed for run in listed(path)]


def test_there_are_sets_and_each_names_cacla_or_icac() -> None:
    assert SETS and all(p.stem.endswith(("_cacla", "_icac")) for p in SETS)


@pytest.mark.parametrize("path", SETS, ids=lambda p: p.name)
def test_every_listed_run_dir_holds_a_run_of_the_set_s_algorithm(path: Path) -> None:
    algo = path.stem.rsplit("_", 1)[1]
    for run in listed(path):
        cfg = load_run_config(run)
        assert cfg.agent.algo == algo, f"{run}: a {cfg.agent.algo} run in {path.name}"


@pytest.mark.parametrize("path", ICAC_SETS, ids=lambda p: p.name)
def test_a_set_and_its_base_hold_the_same_seeds_once_each(path: Path) -> None:
    mine, base = seeds(path), seeds(path.with_name(path.stem[: -len("icac")] + "cacla.txt"))
    assert sorted(mine) == sorted(base) and len(set(mine)) == len(mine)
