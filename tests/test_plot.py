"""icac-plot on small run directories with known returns: the Table 2 numbers it prints, the
Fig. 5 curve data, and the PNG (size, not blank, one colour per algorithm)."""

from __future__ import annotations

import dataclasses
import gzip
import json
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from icac.services.config import build_config
from icac.services.metrics import MetricsLog
from icac.services.plot import ALGOS, group, load_run, main, mean_curve, stays_above_from

TRAIN_EPISODES = 150
EVALS = (50, 100, 150)
# Final level c per (algo, seed): returns are 0 for the first 50 episodes and c for the last 100,
# so final performance = c and learning speed = 100 c / 150 = 2c / 3.
FINAL = {("icac", 0): 2.0, ("icac", 1): 4.0, ("cacla", 0): 1.0, ("cacla", 1): 3.0}
EVAL_RETURNS = {"icac": (1.0, 2.0, 3.0), "cacla": (0.0, 1.0, 1.0)}  # + seed


def make_run(root: Path, algo: str, seed: int, reward: str = "dense") -> Path:
    run_dir = root / f"{algo}-{reward}-s{seed}"
    run_dir.mkdir()
    cfg = build_config(preset_name="tiny", env="dot", reward=reward, algo=algo, seed=seed)
    (run_dir / "config.json").write_text(cfg.to_json())
    log = MetricsLog(run_dir / "metrics.jsonl")
    log.write("event", what="worker_joined", worker="w0", role="sim")
    for n in range(1, TRAIN_EPISODES + 1):
        ret = FINAL[(algo, seed)] if n > TRAIN_EPISODES - 100 else 0.0
        log.write("episode", worker="w0", episodes=n, return_ext=ret, return_int=0.5)
        if n in EVALS:
            y = EVAL_RETURNS[algo][EVALS.index(n)] + seed
            log.write("eval", eval_id=EVALS.index(n), episodes=n, mean_return=y, success_rate=0.0)
    log.close()
    with (run_dir / "metrics.jsonl").open("a") as f:
        f.write('{"kind": "episode", "episo')  # a torn last line (crash mid-write) is ignored
    return run_dir


@pytest.fixture
def runs(tmp_path: Path) -> list[Path]:
    return [make_run(tmp_path, algo, seed) for algo, seed in FINAL]


def test_curves_are_mean_and_std_over_seeds(runs: list[Path]) -> None:
    groups = group([load_run(d) for d in runs])
    assert list(groups) == [("dot", "dense")]
    assert list(groups[("dot", "dense")]) == ["cacla", "icac"]  # the paper's column order
    x, mean, std = mean_curve(groups[("dot", "dense")]["icac"])
    np.testing.assert_array_equal(x, EVALS)
    np.testing.assert_allclose(mean, [1.5, 2.5, 3.5])
    np.testing.assert_allclose(std, [0.5, 0.5, 0.5])


def test_cli_prints_table_2_and_writes_the_png(
    runs: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "fig" / "curves.png"
    assert main([*map(str, runs), "-o", str(out)]) == 0
    rows = _rows(capsys.readouterr().out)
    assert rows["dot dense"] == ["Deep", "CACLA", "Deep", "ICAC"]
    assert rows["seeds"] == ["2", "2"]
    # cacla: c = 1, 3; icac: c = 2, 4 → speed 2c/3, final c, as mean ± std over the two seeds.
    assert rows["learning speed"] == ["1.33", "±", "0.67", "2.00", "±", "0.67"]
    assert rows["final (100 ep.)"] == ["2.00", "±", "1.00", "3.00", "±", "1.00"]
    # every test trial: cacla (0, 1, 1) and (1, 2, 2), icac (1, 2, 3) and (2, 3, 4)
    assert rows["tests from 0"] == ["1.17", "±", "0.50", "2.50", "±", "0.50"]

    image = mpimg.imread(out)
    assert image.shape[:2] == (450, 600)  # one panel of 6.0 × 4.5 inches at 100 dpi
    assert image[..., :3].std() > 0.05  # not blank
    rgb = (image[..., :3] * 255).round().astype(int)
    for algo, present in (("icac", True), ("cacla", True), ("ddpg", False)):
        colour = np.array(_hex(ALGOS[algo][1]))
        hits = np.all(np.abs(rgb - colour) <= 2, axis=-1).sum()
        assert (hits > 50) == present, (algo, hits)


def test_one_panel_per_setting_and_shorter_final_window(
    runs: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sparse = make_run(tmp_path, "icac", 0, reward="sparse")
    out = tmp_path / "two.png"
    assert main([*map(str, runs), str(sparse), "-o", str(out), "--last", "150"]) == 0
    text = capsys.readouterr().out
    assert "dot sparse" in text and "dot dense" in text
    finals = [line for line in text.splitlines() if line.startswith("final (150 ep.)")]
    assert finals[1].split()[3:] == ["1.33", "±", "0.00"]  # the sparse run: mean of all 150
    assert mpimg.imread(out).shape[:2] == (450, 1200)


def test_runs_cut_to_their_first_episodes_and_tests_from_a_later_episode(
    runs: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [*map(str, runs), "-o", str(tmp_path / "cut.png"), "--episodes", "100"]
    assert main([*argv, "--tests-from", "100"]) == 0
    rows = _rows(capsys.readouterr().out)
    # 50 episodes at 0 then 50 at c: speed = final (the last 100 of 100) = c / 2
    assert rows["learning speed"] == ["1.00", "±", "0.50", "1.50", "±", "0.50"]
    assert rows["final (100 ep.)"] == rows["learning speed"]
    assert rows["tests from 100"] == ["1.50", "±", "0.50", "2.50", "±", "0.50"]  # the trial at 100
    assert main([*argv, "--tests-from", "101"]) == 0  # the trial at 150 is cut
    assert _rows(capsys.readouterr().out)["tests from 101"] == ["—", "—"]
    assert main([*argv[:-1], "200"]) == 0
    assert "has 150 training episodes, fewer than --episodes 200" in capsys.readouterr().err
    assert main([*argv[:-1], "0"]) == 2
    assert "--episodes must be at least 1" in capsys.readouterr().err


def test_the_mean_curve_stays_above_from_its_last_crossing(
    runs: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [*map(str, runs), "-o", str(tmp_path / "stays.png"), "--stays-above"]
    assert main([*argv, "2"]) == 0  # means: cacla (0.5, 1.5, 1.5), icac (1.5, 2.5, 3.5)
    assert _rows(capsys.readouterr().out)["mean ≥ 2 from"] == ["—", "100"]
    assert main([*argv, "1.5"]) == 0  # at the threshold counts
    assert _rows(capsys.readouterr().out)["mean ≥ 1.5 from"] == ["100", "50"]
    dip = dataclasses.replace(load_run(runs[0]), eval_returns=np.array([3.0, 1.0, 3.0]))
    assert stays_above_from([dip], 2.0) == 150  # above at 50, but not from there on
    assert main([*argv, "nan"]) == 2
    assert "--stays-above must be a finite return, not nan" in capsys.readouterr().err


def test_an_archived_run_with_gzipped_metrics_reads_the_same(runs: list[Path]) -> None:
    live = load_run(runs[0])
    metrics = runs[0] / "metrics.jsonl"
    (runs[0] / "metrics.jsonl.gz").write_bytes(gzip.compress(metrics.read_bytes()))
    metrics.unlink()
    archived = load_run(runs[0])
    np.testing.assert_array_equal(archived.eval_returns, live.eval_returns)
    np.testing.assert_array_equal(archived.train_returns, live.train_returns)


def test_bad_run_dirs_are_refused_with_a_reason(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main([str(tmp_path / "missing")]) == 2
    assert "config.json" in capsys.readouterr().err
    run = make_run(tmp_path, "icac", 0)
    (run / "metrics.jsonl").unlink()
    assert main([str(run)]) == 2
    assert "no metrics.jsonl or metrics.jsonl.gz" in capsys.readouterr().err


def test_per_run_lines_show_tests_success_policy_lag_and_wall_clock(
    runs: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lagged = tmp_path / "lagged"
    lagged.mkdir()
    cfg = build_config(preset_name="tiny", env="dot", reward="dense", algo="icac", seed=7)
    (lagged / "config.json").write_text(cfg.to_json())
    lines = [  # a learner's lines: every third episode a success, acted 2 or 4 updates back
        {"kind": "episode", "time": 1000.0 + 2 * n, "episodes": n, "return_ext": 1.0,
         "success": n % 3 == 0, "updates": n, "policy_version": n - 2 - 2 * (n % 2)}
        for n in range(1, 61)
    ] + [{"kind": "eval", "time": 2000.0, "episodes": 60, "mean_return": 4.5}]  # fmt: skip
    (lagged / "metrics.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines))

    argv = [str(runs[0]), str(lagged), "-o", str(tmp_path / "p.png"), "--per-run"]
    assert main([*argv, "--tests-from", "30"]) == 0
    out = capsys.readouterr().out
    head = next(line for line in out.splitlines() if line.startswith("run "))
    assert head.split() == ["run", "algo", "seed", "episodes", "tests", "from", "30", "train",
                            "success", "%", "policy", "lag", "wall", "(s)"]  # fmt: skip
    cells = {line.split()[0]: line.split()[1:] for line in out.splitlines() if line.strip()}
    # episodes 31-60 hold 10 successes; the lag is 4 on odd episodes, 2 on even; 59 × 2 s
    assert cells[str(lagged)] == ["Deep", "ICAC", "7", "60", "4.50", "33", "3.0", "118"]
    # the fixture's lines carry no success or lag; its tests from 30 are 1, 2 and 3
    assert cells[str(runs[0])][:6] == ["Deep", "ICAC", "0", "150", "2.00", "—"]
    assert cells[str(runs[0])][6] == "—"


def _rows(text: str) -> dict[str, list[str]]:
    """icac-plot's table: row label → its cells, split on whitespace."""
    return {line[:20].strip(): line[20:].split() for line in text.splitlines() if line.strip()}


def _hex(colour: str) -> tuple[int, int, int]:
    import matplotlib.colors as mcolors

    r, g, b = mcolors.to_rgb(colour)
    return round(255 * r), round(255 * g), round(255 * b)
