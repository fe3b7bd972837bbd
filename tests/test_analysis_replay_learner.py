"""analysis/replay_learner.py: a run's episode log, trained on again in process and tested."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numpy as np
import torch

from icac.agent.actor_core import ActorCore
from icac.agent.loop import rollout
from icac.protocol.messages import Array, EpisodeMsg
from icac.services.config import build_config
from icac.services.episode_log import EpisodeLog, LoggedEpisode
from icac.sim_workers.make import make_env


def _run_dir(tmp_path: Path, episodes: int) -> Path:
    """A Dot run dir as the learner leaves it: config.json and an episode log, with r_int 99."""
    cfg = build_config(preset_name="tiny", env="dot", reward="dense", algo="icac", seed=3)
    cfg.schedule.eval_episodes = 2
    cfg.agent.rate.min_size = 8  # train from the first episodes
    run = tmp_path / "dot-dense-icac-s3"
    run.mkdir()
    (run / "config.json").write_text(cfg.to_json())
    env = make_env(cfg.env)
    torch.manual_seed(cfg.agent.seed)  # the logged policy, not whatever earlier tests left
    actor = ActorCore(cfg.agent, cfg.obs_shape, 2, env.unwrapped.action_scale_deg)
    rng = np.random.default_rng(0)
    log = EpisodeLog(run)
    for seq in range(episodes):
        ep = rollout(env, actor, rng, explore=True)
        msg = EpisodeMsg(worker_id="sim-0", worker_kind="sim", seq=seq, policy_version=0,
                         obs=Array.from_numpy(ep.obs), actions=Array.from_numpy(ep.actions),
                         rewards=Array.from_numpy(ep.rewards), terminated=ep.terminated,
                         truncated=not ep.terminated, success=ep.success,
                         env_steps_per_s=100.0)  # fmt: skip
        bogus = np.full(ep.length, 99.0)
        log.append(LoggedEpisode.build(msg, bogus, bogus))
    log.close()
    return run


def test_the_log_is_trained_on_again_and_tested_every_n_episodes(
    load_analysis: Callable[[str], ModuleType], tmp_path: Path, capsys
) -> None:
    module = load_analysis("replay_learner")
    run = _run_dir(tmp_path, 6)
    lines = module.replay(run, every=3, seed=None)
    assert [line["episodes"] for line in lines] == [3, 6]
    assert lines[-1]["updates"] > lines[0]["updates"] > 0  # Dot's tiny preset: per transition
    assert all(0.0 <= line["r_int_per_step"] <= 1.0 for line in lines)  # scored again, not 99
    assert all(line["itm_nodes"] >= 1 for line in lines)
    assert all(line["mean_return"] <= 10.0 for line in lines)
    again = module.replay(run, every=3, seed=None)
    assert again == lines  # deterministic given the run's seed
    assert module.main([str(run), "--every", "0"]) == 2
    assert module.main([str(tmp_path)]) == 2 and "no episodes.log" in capsys.readouterr().err
