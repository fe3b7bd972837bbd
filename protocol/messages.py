"""The messages of schema version 1: pydantic models, ``extra="forbid"``, frozen.

Each model's ``max_bytes`` is the largest encoded payload a receiver accepts for it (checked before
decoding). Field meanings, units and the protocols around them: protocol/README.md.
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    StringConstraints,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from icac.protocol.arrays import Array
from icac.protocol.keys import validate_name

SCHEMA_VERSION = 1
SCHEMA_VERSION_ERROR = "schema_version"  # pydantic error type of a wrong schema_version
LENGTH_MISMATCH = "length_mismatch"  # pydantic error type of parallel lists of unequal length

KiB = 1024
MiB = 1024 * KiB
INT64_MAX = 2**63 - 1
MAX_TARGETS = 1000
MAX_TENSORS = 256
MAX_TEXT = 128  # fingerprint and tensor names


def _name(value: str, info: ValidationInfo) -> str:
    return validate_name(value, info.field_name or "name")


Count = Annotated[int, Field(ge=0, le=INT64_MAX)]
Rate = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
Name = Annotated[str, AfterValidator(_name)]  # a key segment: worker ids and run names


def _not_nil(value: Any) -> Any:
    if value is None:
        raise ValueError("nil is not a value on the wire: leave the field out")
    return value


# A count that may be left out (None in Python, absent on the wire; nil is rejected).
OptionalCount = Annotated[Count | None, BeforeValidator(_not_nil)]
WorkerKind = Literal["sim", "robot"]
Algo = Literal["icac", "cacla", "ddpg"]
Text = Annotated[str, StringConstraints(min_length=1, max_length=MAX_TEXT)]
Targets = Annotated[list[Count], Field(min_length=1, max_length=MAX_TARGETS)]


class Message(BaseModel):
    """Base of every wire message: a schema version equal to SCHEMA_VERSION, no unknown fields."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    max_bytes: ClassVar[int] = 64 * KiB

    schema_version: int = SCHEMA_VERSION

    @field_validator("schema_version", mode="before")
    @classmethod
    def _same_version(cls, value: Any) -> int:
        if type(value) is not int or value != SCHEMA_VERSION:
            raise PydanticCustomError(
                SCHEMA_VERSION_ERROR,
                "schema_version {got} is not {want}, the version this build speaks",
                {"got": repr(value), "want": SCHEMA_VERSION},
            )
        return value


class HelloMsg(Message):
    """Worker → learner, the payload of a ``get`` on ``hello`` when the worker starts."""

    worker_id: Name
    worker_kind: WorkerKind


class WelcomeMsg(Message):
    """Learner → worker, the reply to a hello: the run's config and the worker's next seq."""

    run: Name
    next_seq: Count  # one past the highest seq of this worker the learner has stored or pending
    policy_version: Count  # the learner's newest policy version
    config_json: Annotated[str, StringConstraints(min_length=2)]  # the run's resolved config


class EpisodeMsg(Message):
    """One finished training episode, worker → learner on ``episode/<worker_id>``."""

    max_bytes: ClassVar[int] = 16 * MiB

    worker_id: Name
    worker_kind: WorkerKind
    seq: Count
    policy_version: Count
    obs: Array  # uint8 [T+1, H, W, C]
    actions: Array  # float32 [T, A], each in [-1, 1]
    rewards: Array  # float32 [T], extrinsic
    terminated: bool
    truncated: bool
    success: bool
    env_steps_per_s: Rate


class AckMsg(Message):
    """Learner → worker on ``ack/<worker_id>``: the episode ``seq`` is stored, was already, or is
    held (received, waiting for the rate limiter: keep it, resend only after the longest wait).

    ``policy_version``: in a ``transport.sync`` run, the version of the policy trained on the
    episode, which the worker acts its next episode with; absent otherwise."""

    worker_id: Name
    seq: Count
    status: Literal["stored", "duplicate", "held"]
    policy_version: OptionalCount = None


class PolicyMsg(Message):
    """Encoder + actor weights, learner → workers on ``policy`` (and the policy queryable)."""

    max_bytes: ClassVar[int] = 64 * MiB  # DDPG at 84×84 needs more: pass max_bytes to the codec

    version: Count
    fingerprint: Text
    algo: Algo
    tensors: Annotated[dict[Text, Array], Field(min_length=1, max_length=MAX_TENSORS)]


class EvalRequestMsg(Message):
    """Learner → one worker on ``eval/request/<worker_id>``: test the policy on these targets."""

    eval_id: Count
    worker_id: Name
    policy_version: Count
    targets: Targets


class EvalResultMsg(Message):
    """Worker → learner on ``eval/result/<worker_id>``: one return and success flag per target."""

    eval_id: Count
    worker_id: Name
    policy_version: Count  # the requested version, which the worker evaluated
    targets: Targets
    returns: Annotated[list[Finite], Field(min_length=1, max_length=MAX_TARGETS)]
    successes: Annotated[list[bool], Field(min_length=1, max_length=MAX_TARGETS)]

    @model_validator(mode="after")
    def _parallel_lists(self) -> EvalResultMsg:
        lengths = (len(self.targets), len(self.returns), len(self.successes))
        if len(set(lengths)) != 1:
            raise PydanticCustomError(
                LENGTH_MISMATCH,
                "targets, returns and successes have lengths {lengths}; they must be equal",
                {"lengths": lengths},
            )
        return self


class StatsMsg(Message):
    """Worker → anyone on ``stats/<worker_id>``, about once a second; counters since start."""

    worker_id: Name
    worker_kind: WorkerKind
    episodes: Count
    env_steps: Count
    env_steps_per_s: Rate
    policy_version: Count
    unacked: Count
    resends: Count


MESSAGES: tuple[type[Message], ...] = (
    HelloMsg,
    WelcomeMsg,
    EpisodeMsg,
    AckMsg,
    PolicyMsg,
    EvalRequestMsg,
    EvalResultMsg,
    StatsMsg,
)
