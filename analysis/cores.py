"""The env of a run and the learner and actor cores the distributed system would run on it,
built once for every in-process analysis script."""

from __future__ import annotations

import gymnasium as gym

from icac.agent.actor_core import ActorCore
from icac.agent.config import AgentConfig
from icac.agent.learner_core import LearnerCore
from icac.services.config import RunConfig, env_spec
from icac.sim_workers.make import make_env


def build_cores(base: RunConfig, agent: AgentConfig) -> tuple[gym.Env, LearnerCore, ActorCore]:
    """`base`'s env, and a LearnerCore and ActorCore with `agent`'s config for its spaces."""
    env = make_env(base.env)
    action_dim = env_spec(base.env.name).action_dim
    learner = LearnerCore(agent, base.obs_shape, action_dim)
    actor = ActorCore(agent, base.obs_shape, action_dim, env.unwrapped.action_scale_deg)
    return env, learner, actor
