"""icac-experiment runs a grid through the real system, skips finished cells, then plots."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import numpy as np
from conftest import metrics, wait_for

from icac.services import experiment, run_lock
from icac.services.episode_log import EpisodeLog


def test_a_small_grid_runs_skips_finished_cells_and_plots(tmp_path, capsys):
    override = tmp_path / "override.json"
    override.write_text(json.dumps({"schedule": {"eval_every": 5, "eval_episodes": 3}}))
    out = tmp_path / "grid"
    argv = ["--out", str(out), "--env", "dot", "--algos", "icac", "cacla", "--rewards", "dense",
            "--seeds", "0", "--episodes", "10", "--workers", "1", "--preset", "tiny",
            "--config", str(override)]  # fmt: skip
    assert experiment.main(argv) == 0
    for algo in ("icac", "cacla"):
        run = out / f"dot-dense-{algo}-s0"
        assert [e["episodes"] for e in metrics(run, "eval")] == [5, 10]
        assert experiment.finished(run, 10) and not experiment.finished(run, 11)
    assert (out / "learning_curves.png").stat().st_size > 1000
    first = capsys.readouterr().out
    assert "Deep ICAC" in first and "Deep CACLA" in first

    assert experiment.main(argv) == 0  # again: both cells are skipped, the plot is redrawn
    second = capsys.readouterr().out
    assert second.count("finished earlier, skipped") == 2


def _grid_argv(tmp_path, seeds: list[str], episodes: str, agent: dict | None = None) -> list[str]:
    override = tmp_path / "override.json"
    config = {"schedule": {"eval_every": 5, "eval_episodes": 3}, "agent": agent or {}}
    override.write_text(json.dumps(config))
    return ["--out", str(tmp_path / "grid"), "--env", "dot", "--algos", "cacla", "--rewards",
            "dense", "--seeds", *seeds, "--episodes", episodes, "--workers", "1", "--preset",
            "tiny", "--config", str(override)]  # fmt: skip


def test_jobs_run_cells_side_by_side_and_a_cell_claimed_elsewhere_is_skipped(tmp_path, capsys):
    argv = [*_grid_argv(tmp_path, ["0", "1", "2"], "10"), "--jobs", "2", "--progress-every", "1"]
    claimed = tmp_path / "grid" / "dot-dense-cacla-s2"
    with run_lock.hold(claimed, name=experiment.CLAIM_NAME):  # another icac-experiment has it
        assert experiment.main(argv) == 0
    text = capsys.readouterr().out
    assert f"dot-dense-cacla-s2: in use by pid {os.getpid()}, skipped" in text
    assert "1 cell(s) in use by another process were skipped" in text
    for seed in (0, 1):
        run = tmp_path / "grid" / f"dot-dense-cacla-s{seed}"
        assert experiment.finished(run, 10)
        assert "icac-run: done" in (run / "logs" / "icac-run.log").read_text()
    assert "episodes " in text  # the running cells' summary lines
    assert not (claimed / "config.json").exists()

    assert experiment.main(argv) == 0  # again, the claim gone: only the skipped cell runs
    text = capsys.readouterr().out
    assert text.count("finished earlier, skipped") == 2
    assert experiment.finished(claimed, 10)


def test_a_stopped_grid_resumes_where_it_stopped(tmp_path, capsys):
    argv = [sys.executable, "-m", "icac.services.experiment",
            *_grid_argv(tmp_path, ["0", "1"], "100000"), "--jobs", "2"]  # fmt: skip
    out = (tmp_path / "experiment.out").open("wb")
    proc = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    runs = [tmp_path / "grid" / f"dot-dense-cacla-s{seed}" for seed in (0, 1)]
    try:
        wait_for(lambda: all(len(metrics(r, "episode")) >= 5 for r in runs), 240, "two cells up")
        proc.send_signal(signal.SIGTERM)  # a kill, which reaches icac-experiment alone
        assert proc.wait(timeout=120) == 130
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        out.close()
    assert (
        "stopped by signal; run the same command to resume"
        in (tmp_path / "experiment.out").read_text()
    )
    for run in runs:
        assert run_lock.holder(run) is None  # every learner ended
        assert any(e["what"] == "checkpoint" for e in metrics(run, "event"))
    budget = max(len(metrics(run, "episode")) for run in runs) + 5
    assert experiment.main(_grid_argv(tmp_path, ["0", "1"], str(budget))) == 0
    assert capsys.readouterr().out.count(": resuming") == 2
    for run in runs:
        assert experiment.finished(run, budget)
        assert len(metrics(run, "episode")) >= budget


def test_a_finished_cell_given_more_episodes_trains_on_with_a_new_worker_stream(tmp_path, capsys):
    run = tmp_path / "grid" / "dot-dense-cacla-s0"
    learn_early = {"rate": {"min_size": 16}}
    assert experiment.main(_grid_argv(tmp_path, ["0"], "10", learn_early)) == 0
    assert experiment.main(_grid_argv(tmp_path, ["0"], "20", learn_early)) == 0
    assert "dot-dense-cacla-s0: extending (10 episodes done)" in capsys.readouterr().out
    assert experiment.finished(run, 20)
    assert [e["episodes"] for e in metrics(run, "eval")] == [5, 10, 15, 20]
    episodes = metrics(run, "episode")
    assert [r["seq"] for r in episodes] == list(range(20))
    resumed = [e for e in metrics(run, "event") if e["what"] == "resumed"]
    assert [(e["episodes"], e["from_checkpoint"]) for e in resumed] == [(10, True)]
    assert episodes[-1]["updates"] > episodes[9]["updates"]  # trained on, not restarted
    log = EpisodeLog(run)
    try:
        first_frames = {r.episode.seq: r.episode.obs.to_numpy()[0] for r in log}
    finally:
        log.close()
    # the worker of the second start does not replay the first start's targets
    assert not np.array_equal(first_frames[0], first_frames[10])
