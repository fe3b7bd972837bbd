"""analysis/paired_runs.py: a variant's runs against the same seeds' base runs."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import pytest
from conftest import write_run_dir

from icac.services.config import ConfigError


def make_run(root: Path, name: str, seed: int, trials: dict[int, float]) -> Path:
    """A run dir of ``seed`` whose test trials at the given episodes return the given means."""
    lines = [{"kind": "eval", "episodes": e, "mean_return": r} for e, r in trials.items()]
    return write_run_dir(root, name, lines, seed=seed)


@pytest.fixture
def paired_runs(load_analysis: Callable[[str], ModuleType]) -> ModuleType:
    return load_analysis("paired_runs")


def test_the_table_pairs_seeds_over_the_chosen_trials(paired_runs, tmp_path, capsys) -> None:
    base = [
        make_run(tmp_path, "b1", 1, {250: 0.0, 500: 4.0, 750: 6.0}),
        make_run(tmp_path, "b2", 2, {250: 9.0, 500: 5.0, 750: 5.0}),
        make_run(tmp_path, "b3", 3, {500: 2.0, 750: 2.0}),
    ]
    variant = [
        make_run(tmp_path, "v1", 1, {250: 9.0, 500: 6.0, 750: 7.0}),
        make_run(tmp_path, "v2", 2, {250: 0.0, 500: 5.0, 750: 8.0}),
        make_run(tmp_path, "v4", 4, {500: 9.0}),
    ]
    argv = ["--from", "500", "--to", "750", "--base", *map(str, base), "--variant"]
    assert paired_runs.main([*argv, *map(str, variant)]) == 0
    out, err = capsys.readouterr()
    assert "| 1 | 5.00 | 6.50 | +1.50 |" in out  # the trial at 250 is left out
    assert "| 2 | 5.00 | 6.50 | +1.50 |" in out
    assert "variant − base +1.50 ± 0.00" in out and "higher on 2 of 2" in out
    assert "95% confidence interval of the difference [+1.50, +1.50]" in out
    assert "one-sided 95% bound: variant − base ≥ +1.50" in out
    assert "needs 2 pairs" in out  # no spread: the fewest a paired test takes
    assert "only in the base set: seeds [3]" in err and "only in the variant set: seeds [4]" in err


def test_sets_of_runs_read_from_files_pair_as_the_same_dirs_given_inline(
    paired_runs, tmp_path, capsys
) -> None:
    base = [make_run(tmp_path, f"b{s}", s, {500: 4.0 + s}) for s in (1, 2)]
    variant = [make_run(tmp_path, f"v{s}", s, {500: 5.0 + 2 * s}) for s in (1, 2)]
    (tmp_path / "base.txt").write_text("# base\n" + "".join(f"{d}\n" for d in base))
    (tmp_path / "variant.txt").write_text("\n".join(map(str, variant)))
    assert paired_runs.main(["--base", *map(str, base), "--variant", *map(str, variant)]) == 0
    inline = capsys.readouterr().out
    argv = ["--base", f"@{tmp_path / 'base.txt'}", "--variant", f"@{tmp_path / 'variant.txt'}"]
    assert paired_runs.main(argv) == 0
    assert capsys.readouterr().out == inline and "variant − base +2.50" in inline


def test_the_statistics_are_student_s_paired_t(paired_runs) -> None:
    result = paired_runs.pair({1: 5.0, 2: 6.0, 3: 7.0}, {1: 6.0, 2: 8.0, 3: 7.0})
    assert result.mean == pytest.approx(1.0)
    assert result.se == pytest.approx(1.0 / 3**0.5)
    assert result.t == pytest.approx(3**0.5)
    assert result.p == pytest.approx(0.2254, abs=1e-4)  # t = √3, 2 degrees of freedom
    half = 4.303 / 3**0.5  # t at 0.05 with 2 degrees of freedom, times the standard error
    assert (result.low, result.high) == pytest.approx((1.0 - half, 1.0 + half), abs=1e-3)
    one_side = 2.920 / 3**0.5  # t at 0.10 two-sided (0.05 on one side), 2 degrees of freedom
    assert result.floor == pytest.approx(1.0 - one_side, abs=1e-3)


@pytest.mark.parametrize(("t", "df", "p"), [(2.365, 7, 0.0500), (12.706, 1, 0.0500), (0.0, 3, 1.0)])
def test_two_sided_p_matches_the_t_table(paired_runs, t: float, df: int, p: float) -> None:
    assert paired_runs.t_two_sided_p(t, df) == pytest.approx(p, abs=2e-4)


@pytest.mark.parametrize(("df", "t"), [(1, 12.706), (6, 2.447), (19, 2.093), (1000, 1.962)])
def test_t_critical_matches_the_t_table(paired_runs, df: int, t: float) -> None:
    assert paired_runs.t_critical(df) == pytest.approx(t, abs=1e-3)


@pytest.mark.parametrize(("mean", "sd", "n"), [(0.2, 0.31, 19), (-1.0, 1.0, 8), (0.5, 0.0, 2)])
def test_pairs_needed_is_the_normal_approximation(paired_runs, mean, sd, n) -> None:
    assert paired_runs.pairs_needed(mean, sd) == n  # ((1.960 + 0.842) · sd / mean)², rounded up
    assert paired_runs.pairs_needed(0.0, 1.0) == float("inf")


def test_bad_sets_are_refused_with_the_reason(paired_runs, tmp_path, capsys) -> None:
    one = make_run(tmp_path, "a", 1, {500: 1.0})
    twin = make_run(tmp_path, "b", 1, {500: 2.0})
    with pytest.raises(ConfigError, match="two runs of seed 1"):
        paired_runs.by_seed([one, twin], 0, 1000)
    with pytest.raises(ConfigError, match="needs two"):
        paired_runs.pair({1: 1.0}, {1: 2.0})
    assert paired_runs.main(["--from", "900", "--base", str(one), "--variant", str(twin)]) == 2
    assert "no test trial from 900" in capsys.readouterr().err


def test_running_gives_the_comparison_over_the_lowest_n_seeds(
    paired_runs, tmp_path, capsys
) -> None:
    means = {3: (5.0, 6.0), 1: (5.0, 8.0), 2: (6.0, 7.0)}  # differences +1, +3, +1 by seed 3, 1, 2
    base = [make_run(tmp_path, f"b{s}", s, {500: b}) for s, (b, _) in means.items()]
    variant = [make_run(tmp_path, f"v{s}", s, {500: v}) for s, (_, v) in means.items()]
    argv = ["--base", *map(str, base), "--variant", *map(str, variant)]
    assert paired_runs.main(argv) == 0
    assert "| seeds | up to seed |" not in capsys.readouterr().out
    assert paired_runs.main([*argv, "--running"]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| 2 | 2 |")]
    two = paired_runs.pair({1: 5.0, 2: 6.0}, {1: 8.0, 2: 7.0})  # seeds 1 and 2: +3, +1
    assert rows == [f"| 2 | 2 | +2.00 | 1.00 | [{two.low:+.2f}, {two.high:+.2f}] | {two.p:.3f} |"]
    whole = paired_runs.pair(
        {s: b for s, (b, _) in means.items()}, {s: v for s, (_, v) in means.items()}
    )
    assert paired_runs.running(whole).splitlines()[-1].startswith(f"| 3 | 3 | {whole.mean:+.2f} |")
