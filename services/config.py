"""The resolved configuration of one run: environment, schedule and the agent's hyperparameters.

One typed model is the single source of truth; it is written to ``RUN_DIR/config.json`` and every
process of the run (learner, workers) builds its pieces from it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PositiveInt, ValidationError, model_validator

from icac.agent.config import AgentConfig, Algo
from icac.agent.presets import PresetName, image_hw, preset
from icac.protocol.keys import validate_name

EnvName = Literal["reach", "grasp", "dot"]


class ConfigError(ValueError):
    """A configuration file or flag combination that cannot be used; the message says why."""


RewardMode = Literal["dense", "sparse"]


@dataclass(frozen=True)
class EnvSpec:
    """What the learner must know of an env without building it: action size, longest episode."""

    action_dim: int
    max_steps: int


# grasp allows 50 steps: the real NICO's self-learning cycle (Sec. 3.2.3) runs up to 50 actions.
ENV_SPECS: dict[str, EnvSpec] = {
    "reach": EnvSpec(action_dim=3, max_steps=10),
    "grasp": EnvSpec(action_dim=2, max_steps=50),
    "dot": EnvSpec(action_dim=2, max_steps=5),
}


def env_spec(name: str) -> EnvSpec:
    """The EnvSpec of env ``name``."""
    if name not in ENV_SPECS:
        raise ConfigError(f"unknown env {name!r}; choose one of {sorted(ENV_SPECS)}")
    return ENV_SPECS[name]


class EnvConfig(BaseModel):
    """Which simulated robot, its reward setting and the learner's image size (H, W)."""

    model_config = ConfigDict(extra="forbid")

    name: EnvName = "reach"
    reward: RewardMode = "dense"
    image_size: tuple[PositiveInt, PositiveInt] = (84, 84)
    # action units beyond the joint limits: joint = clip((1 + room)·a, −1, 1)·limit, so the
    # limits lie inside the actor's tanh range; 0 is the paper's joint = a·limit
    action_room: float = Field(0.0, ge=0.0, le=1.0)


class ScheduleConfig(BaseModel):
    """Episode budget, the paper's test trials (Sec. 3.2.1), publication and checkpoints."""

    model_config = ConfigDict(extra="forbid")

    episodes: PositiveInt = 10_000  # training episodes ingested before the learner stops
    eval_every: PositiveInt = 250  # training episodes between test trials
    eval_episodes: PositiveInt = 20  # held-out targets per test trial
    publish_every: PositiveInt = 1  # updates between policy publications (5 until 18 Dec 2026)
    checkpoint_every: PositiveInt = 250  # training episodes between checkpoints
    metrics_every: PositiveInt = 10  # updates between `update` lines in metrics.jsonl


class TransportConfig(BaseModel):
    """Worker-side delivery rules (see protocol/README.md)."""

    model_config = ConfigDict(extra="forbid")

    window: PositiveInt = 2  # unacked episodes a worker may have in flight: the back-pressure
    resend_after_s: float = Field(5.0, gt=0)  # first resend of an unacked episode
    max_resend_after_s: float = Field(30.0, gt=0)  # backoff cap
    # Algorithm 1's loop through the system: the learner acks an episode only after the updates
    # it owes, with the policy they made, and the worker acts its next episode with that policy
    # (each worker waits for its ack whatever the window). One worker: policy lag 0; N: about
    # N - 1. The default since 18 Dec 2026 (before: false, the workers acting ~2 x window + 1
    # updates behind; benchmarks/sync_cost.py: the same episodes/s here, the learner sets them).
    sync: bool = True

    @model_validator(mode="before")
    @classmethod
    def _older_config(cls, data: Any) -> Any:
        """A section naming ``window`` but not ``sync`` is a config.json written before sync
        existed (every run config names every field): it resumes free-running, as it ran."""
        if isinstance(data, dict) and "window" in data and "sync" not in data:
            return {**data, "sync": False}
        return data


DEFAULT_RUN = "icac"  # the run name, the Zenoh key prefix icac/<run>/


class RunConfig(BaseModel):
    """Everything that defines a run; ``config.json`` in the run directory."""

    model_config = ConfigDict(extra="forbid")

    run: str = DEFAULT_RUN
    preset: PresetName = "quick"
    env: EnvConfig = EnvConfig()
    schedule: ScheduleConfig = ScheduleConfig()
    transport: TransportConfig = TransportConfig()
    agent: AgentConfig = AgentConfig()

    @property
    def obs_shape(self) -> tuple[int, int, int]:
        """Observation shape (H, W, 3) the learner and every worker agree on."""
        h, w = self.env.image_size
        return (h, w, 3)

    def to_json(self) -> str:
        """Pretty JSON for ``config.json``."""
        return self.model_dump_json(indent=2)


def build_config(
    *,
    preset_name: PresetName,
    env: EnvName,
    reward: RewardMode,
    algo: Algo,
    seed: int,
    episodes: int | None = None,
    run: str = DEFAULT_RUN,
    config_file: Path | None = None,
) -> RunConfig:
    """Resolve a run's config: preset defaults, then ``--config FILE`` overrides, then flags.

    The file is JSON with any subset of RunConfig's fields (nested objects merge key by key).
    Device and precision "auto" are resolved here, on the learner's machine: device to "cpu" or
    "cuda" (an explicit "cuda" must find a GPU), precision to "bf16" where that device computes
    bf16 natively, else "fp32".
    """
    validate_name(run, "run name")
    agent = preset(preset_name, env).model_copy(update={"algo": algo, "seed": seed})
    base = RunConfig(
        run=run,
        preset=preset_name,
        env=EnvConfig(name=env, reward=reward, image_size=image_hw(preset_name, env)),
        agent=agent,
    )
    data = base.model_dump()
    if config_file is not None:
        data = deep_merge(data, _read_json(config_file))
    if episodes is not None:
        data["schedule"]["episodes"] = episodes
    try:
        cfg = RunConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(f"invalid configuration: {err}") from err
    if cfg.agent.device != "cpu" or cfg.agent.precision == "auto":
        _resolve_device_and_precision(cfg)  # config.json records what this machine runs
    return cfg


def _resolve_device_and_precision(cfg: RunConfig) -> None:
    """Device and precision "auto" → what runs here; "cuda" without a GPU is a ConfigError."""
    from icac.agent.networks import resolve_device, resolve_precision  # torch, only when needed

    try:
        device = resolve_device(cfg.agent.device)
    except ValueError as err:
        raise ConfigError(str(err)) from err
    cfg.agent.device = device.type
    cfg.agent.precision = resolve_precision(cfg.agent.precision, device)


def load_run_config(run_dir: Path) -> RunConfig:
    """Read ``RUN_DIR/config.json`` written by an earlier start of the same run."""
    path = run_dir / "config.json"
    try:
        return RunConfig.model_validate(_read_json(path))
    except ValidationError as err:
        raise ConfigError(f"{path} is not a valid icac run config: {err}") from err


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError as err:
        raise ConfigError(f"config file {path} does not exist") from err
    except (OSError, json.JSONDecodeError) as err:
        raise ConfigError(f"cannot read config file {path}: {err}") from err
    if not isinstance(data, dict):
        raise ConfigError(f"config file {path} must hold a JSON object, not {type(data).__name__}")
    return data


def deep_merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``override`` applied: nested dicts merge key by key, other values replace."""
    merged = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = deep_merge(merged[key], value)
        else:
            merged[key] = value
    return merged
