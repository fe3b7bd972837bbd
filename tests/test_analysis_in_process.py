"""analysis/in_process.py: an in-process run becomes a run directory icac-plot reads."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numpy as np

from icac.services.plot import learning_stats, load_run


def test_an_in_process_run_is_a_run_directory_icac_plot_reads(
    load_analysis: Callable[[str], ModuleType], tmp_path: Path, capsys
) -> None:
    main = load_analysis("in_process").main
    overrides = tmp_path / "overrides.json"
    overrides.write_text(json.dumps({"schedule": {"eval_every": 3, "eval_episodes": 2}}))
    out = tmp_path / "reach-sparse-ddpg-s1"
    argv = ["--algo", "ddpg", "--seed", "1", "--preset", "tiny", "--episodes", "7"]
    assert main([*argv, "--out", str(out), "--config", str(overrides)]) == 0
    run = load_run(out)
    assert (run.setting, run.algo, run.seed) == (("reach", "sparse"), "ddpg", 1)
    assert run.eval_episodes.tolist() == [3, 6]  # every 3 training episodes, none at 7
    assert len(run.train_returns) == 7
    assert learning_stats(run)[0] == run.train_returns.mean()
    assert capsys.readouterr().out.count("test trial at") == 2
    evals = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    evals = [e for e in evals if e["kind"] == "eval"]
    assert [len(e["returns"]) for e in evals] == [2, 2]  # per target, as the learner logs them
    assert all(sum(e["returns"]) / 2 == e["mean_return"] for e in evals)
    lines = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert not any("itm_nodes" in line for line in lines)  # DDPG has no map
    (env,) = [json.loads(line) for line in (out / "environment.jsonl").read_text().splitlines()]
    assert env["role"] == "in_process" and env["packages"]["torch"]
    # a second run into the same directory is refused, and the first run's files are kept
    before = (out / "metrics.jsonl").read_text()
    assert main([*argv, "--out", str(out)]) == 2
    assert "already holds" in capsys.readouterr().err
    assert (out / "metrics.jsonl").read_text() == before
    blocked = tmp_path / "a-file"
    blocked.write_text("")
    assert main([*argv, "--out", str(blocked / "run")]) == 2
    assert "cannot write the run directory" in capsys.readouterr().err


def test_a_lagged_in_process_run_logs_its_policy_lag_for_icac_plot(
    load_analysis: Callable[[str], ModuleType], tmp_path: Path, capsys
) -> None:
    main = load_analysis("in_process").main
    overrides = tmp_path / "overrides.json"
    overrides.write_text(json.dumps({"agent": {"rate": {"min_size": 1}}}))
    out = tmp_path / "reach-sparse-icac-s1"
    argv = ["--seed", "1", "--preset", "tiny", "--episodes", "6", "--config", str(overrides)]
    assert main([*argv, "--out", str(out), "--policy-lag", "2"]) == 0
    lags = load_run(out).train_lag.tolist()
    assert lags[0] == 0 and max(lags) == 2 and all(0 <= lag <= 2 for lag in lags), lags
    lines = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    nodes = [line["itm_nodes"] for line in lines if line["kind"] == "episode"]
    assert len(nodes) == 6 and min(nodes) >= 2, nodes  # the map after each ingested episode
    assert main([*argv, "--out", str(tmp_path / "other"), "--policy-lag", "-1"]) == 2
    assert "--policy-lag must be 0 or more, got -1" in capsys.readouterr().err
    assert not (tmp_path / "other").exists()


def test_the_acting_stream_is_the_runs_a_system_workers_or_a_fresh_one(
    load_analysis: Callable[[str], ModuleType],
) -> None:
    from icac.services.config import build_config
    from icac.sim_workers.worker import worker_rng

    module = load_analysis("in_process")
    cfg = build_config(preset_name="tiny", env="reach", reward="sparse", algo="icac", seed=3)
    first = {name: module.stream(cfg, name).random(4).tolist() for name in module.STREAMS}
    assert first["run"] == np.random.default_rng(3).random(4).tolist()  # the learner's seed
    assert first["worker"] == worker_rng(cfg, "sim-0").random(4).tolist()
    assert len({tuple(v) for v in first.values()}) == 3
    assert module.parser().parse_args(["--out", "x"]).stream == "worker"  # as the system acts


def test_the_learners_stream_is_its_seeds_one_apart_or_the_acting_streams(
    load_analysis: Callable[[str], ModuleType], tmp_path: Path, monkeypatch
) -> None:
    from icac.services.config import build_config

    module = load_analysis("in_process")
    cfg = build_config(preset_name="tiny", env="reach", reward="sparse", algo="icac", seed=3)
    words = {
        (name, acting): module.learner_stream(cfg, name, acting).random(4).tolist()
        for name in module.LEARNER_STREAMS
        for acting in module.STREAMS
    }
    assert words["seed", "fresh"] == np.random.default_rng(3).random(4).tolist()  # LearnerCore's
    for acting in module.STREAMS:  # "actor" shares the acting stream's words from the first
        assert words["actor", acting] == module.stream(cfg, acting).random(4).tolist()
        assert words["apart", acting] == words["apart", "run"]
    assert words["apart", "run"] not in [
        module.stream(cfg, a).random(4).tolist() for a in module.STREAMS
    ]
    # the learner draws from the stream named, and the run directory records the streams
    made: dict[str, object] = {}
    build, named = module.build_cores, module.learner_stream
    monkeypatch.setattr(module, "build_cores", lambda *a: made.setdefault("cores", build(*a)))
    monkeypatch.setattr(module, "learner_stream", lambda *a: made.setdefault("rng", named(*a)))
    out = tmp_path / "reach-sparse-icac-s3"
    argv = ["--seed", "3", "--preset", "tiny", "--episodes", "2", "--out", str(out)]
    assert module.main([*argv, "--stream", "fresh", "--learner-stream", "actor"]) == 0
    assert made["cores"][1].rng is made["rng"]
    options = json.loads((out / "in_process.json").read_text())
    assert options == {"stream": "fresh", "learner_stream": "actor", "policy_lag": 0}
    assert module.parser().parse_args(["--out", "x"]).learner_stream == "seed"
