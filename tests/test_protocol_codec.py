"""Wire arrays, the codec (round trips, every reject reason, size before parsing) and the checks."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any, ClassVar

import msgpack
import numpy as np
import pytest
from pydantic import BaseModel, ConfigDict, ValidationError

from icac.protocol import codec
from icac.protocol.arrays import Array
from icac.protocol.codec import DecodeError, RejectReason, decode, encode
from icac.protocol.keys import Keys
from icac.protocol.messages import (
    SCHEMA_VERSION,
    AckMsg,
    EpisodeMsg,
    EvalRequestMsg,
    EvalResultMsg,
    HelloMsg,
    Message,
    PolicyMsg,
    StatsMsg,
    WelcomeMsg,
)
from icac.protocol.validation import (
    EpisodeSpec,
    validate_episode,
    validate_eval_result,
    validate_key,
    validate_policy,
)

README = Path(__file__).resolve().parents[1] / "protocol" / "README.md"
SPEC = EpisodeSpec(obs_shape=(4, 5, 3), action_dim=2, max_steps=3)


def episode(steps: int = 2, **fields: Any) -> EpisodeMsg:
    rng = np.random.default_rng(0)
    base: dict[str, Any] = {
        "worker_id": "sim-0",
        "worker_kind": "sim",
        "seq": 5,
        "policy_version": 3,
        "obs": Array.from_numpy(rng.integers(0, 256, (steps + 1, 4, 5, 3), dtype=np.uint8)),
        "actions": Array.from_numpy(rng.uniform(-1, 1, (steps, 2)).astype(np.float32)),
        "rewards": Array.from_numpy(np.linspace(-1, 10, steps, dtype=np.float32)),
        "terminated": True,
        "truncated": False,
        "success": True,
        "env_steps_per_s": 812.5,
    }
    return EpisodeMsg(**(base | fields))


def policy(**fields: Any) -> PolicyMsg:
    base: dict[str, Any] = {
        "version": 9,
        "fingerprint": "icac-84x84-abc123",
        "algo": "icac",
        "tensors": {
            "actor.0.weight": Array.from_numpy(np.full((20, 16), 0.5, np.float32)),
            "actor.0.bias": Array.from_numpy(np.zeros(20, np.float32)),
        },
    }
    return PolicyMsg(**(base | fields))


def eval_request() -> EvalRequestMsg:
    return EvalRequestMsg(eval_id=4, worker_id="sim-1", policy_version=9, targets=[0, 1, 19])


def eval_result(**fields: Any) -> EvalResultMsg:
    base: dict[str, Any] = {
        "eval_id": 4,
        "worker_id": "sim-1",
        "policy_version": 9,
        "targets": [0, 1, 19],
        "returns": [10.0, -3.25, 0.0],
        "successes": [True, False, False],
    }
    return EvalResultMsg(**(base | fields))


ACK = AckMsg(worker_id="sim-0", seq=5, status="stored")
WELCOME = WelcomeMsg(run="exp1", next_seq=12, policy_version=40, config_json='{"run": "exp1"}')
STATS = StatsMsg(
    worker_id="nico",
    worker_kind="robot",
    episodes=12,
    env_steps=240,
    env_steps_per_s=1.5,
    policy_version=7,
    unacked=1,
    resends=2,
)
SAMPLES: list[Message] = [
    HelloMsg(worker_id="nico", worker_kind="robot"),
    WELCOME,
    episode(),
    ACK,
    AckMsg(worker_id="nico", seq=0, status="duplicate"),
    AckMsg(worker_id="nico", seq=1, status="held"),
    AckMsg(worker_id="sim-0", seq=6, status="stored", policy_version=12),  # a sync run's
    policy(),
    eval_request(),
    eval_result(),
    STATS,
]


def wire(msg: BaseModel, **changes: Any) -> bytes:
    """``msg`` encoded with top-level fields replaced (or removed, with the value ``...``)."""
    obj = msgpack.unpackb(encode(msg))
    obj.update(changes)
    return msgpack.packb({k: v for k, v in obj.items() if v is not ...}, use_bin_type=True)


def reason_of(payload: bytes, cls: type[BaseModel], **kwargs: Any) -> RejectReason:
    with pytest.raises(DecodeError) as info:
        decode(payload, cls, **kwargs)
    assert str(info.value).startswith(info.value.reason.value + ": ")
    return info.value.reason


# --- arrays ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("dtype", ["uint8", "float32", "float64", "int64", "bool"])
def test_array_round_trip_is_a_read_only_view(dtype: str) -> None:
    values = (np.arange(24) % 2).astype(dtype).reshape(2, 3, 4)
    array = Array.from_numpy(values)
    assert array.dtype == dtype
    assert array.shape == (2, 3, 4)
    assert len(array.data) == 24 * np.dtype(dtype).itemsize
    back = array.to_numpy()
    np.testing.assert_array_equal(back, values)
    assert back.dtype == np.dtype(dtype)
    assert not back.flags.writeable
    assert back.base is not None  # a view of the message bytes, not a copy


def test_array_bytes_are_little_endian_c_order() -> None:
    big_endian = np.array([[1, 2], [3, 4]], dtype=">i8").T  # not C-contiguous either
    array = Array.from_numpy(big_endian)
    assert array.data == np.array([1, 3, 2, 4], dtype="<i8").tobytes()
    assert array.data[:8] == b"\x01" + b"\x00" * 7
    np.testing.assert_array_equal(array.to_numpy(), [[1, 3], [2, 4]])


def test_array_scalar_and_empty() -> None:
    assert Array.from_numpy(np.array(2.5)).shape == ()
    assert Array.from_numpy(np.array(2.5)).to_numpy() == 2.5
    assert Array.from_numpy(np.zeros((0, 3), np.float32)).to_numpy().shape == (0, 3)


def test_array_rejects_other_dtypes_and_bad_fields() -> None:
    with pytest.raises(ValueError, match="int32 cannot go on the wire"):
        Array.from_numpy(np.zeros(3, np.int32))
    with pytest.raises(ValidationError, match="needs 12"):
        Array(dtype="float32", shape=(3,), data=b"\x00" * 11)
    with pytest.raises(ValidationError, match="at most 5"):
        Array(dtype="uint8", shape=(1,) * 6, data=b"\x00")
    with pytest.raises(ValidationError, match="bool data bytes"):
        Array(dtype="bool", shape=(1,), data=b"\x02")


# --- round trips ----------------------------------------------------------------------------------


@pytest.mark.parametrize("msg", SAMPLES, ids=lambda m: type(m).__name__)
def test_round_trip(msg: Message) -> None:
    payload = encode(msg)
    for form in (payload, bytearray(payload), memoryview(payload)):
        assert decode(form, type(msg)) == msg


def test_encoding_is_a_plain_map_in_field_order() -> None:
    obj = msgpack.unpackb(encode(episode()))
    assert list(obj)[:3] == ["schema_version", "worker_id", "worker_kind"]
    assert obj["schema_version"] == SCHEMA_VERSION
    assert list(obj["actions"]) == ["dtype", "shape", "data"]
    assert obj["actions"]["shape"] == [2, 2]
    assert isinstance(obj["actions"]["data"], bytes)


def test_exact_bytes_of_an_array() -> None:
    array = Array.from_numpy(np.array([1.0, -2.0], np.float32))
    assert encode(array) == (
        b"\x83"  # map of 3
        b"\xa5dtype\xa7float32"
        b"\xa5shape\x91\x02"  # [2]
        b"\xa4data\xc4\x08" + b"\x00\x00\x80\x3f" + b"\x00\x00\x00\xc0"  # bin 8: 1.0, -2.0
    )


def test_decoded_episode_arrays_equal_the_sent_ones() -> None:
    sent = episode()
    got = decode(encode(sent), EpisodeMsg)
    np.testing.assert_array_equal(got.obs.to_numpy(), sent.obs.to_numpy())
    np.testing.assert_array_equal(got.actions.to_numpy(), sent.actions.to_numpy())


def _readme_example(title: str) -> tuple[str, bytes]:
    """The Python source and the hex bytes of README example ``title``."""
    text = README.read_text()
    block = text.split(f"<!-- example: {title} -->", 1)[1]
    source = re.search(r"```python\n(.*?)```", block, re.S)
    hex_dump = re.search(r"```text\n(.*?)```", block, re.S)
    assert source and hex_dump
    hex_bytes = re.findall(r"^\s*((?:[0-9a-f]{2} ?)+)", hex_dump.group(1), re.M)
    return source.group(1), bytes.fromhex("".join(hex_bytes))


@pytest.mark.parametrize("title", ["ack", "array"])
def test_readme_examples_are_what_the_codec_writes(title: str) -> None:
    source, expected = _readme_example(title)
    scope: dict[str, Any] = {}
    exec(source, scope)  # the README's own example code
    assert encode(scope["msg"]) == expected


# --- size limits ----------------------------------------------------------------------------------


def test_oversize_is_rejected_before_unpacking(monkeypatch: pytest.MonkeyPatch) -> None:
    payload = encode(ACK)

    def unpack_must_not_run(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("unpackb called on an oversize payload")

    monkeypatch.setattr(codec.msgpack, "unpackb", unpack_must_not_run)
    assert reason_of(payload, AckMsg, max_bytes=len(payload) - 1) == RejectReason.OVERSIZE
    too_big = b"\x00" * (AckMsg.max_bytes + 1)
    assert reason_of(too_big, AckMsg) == RejectReason.OVERSIZE


def test_limits_per_message_and_raising_the_policy_limit() -> None:
    assert EpisodeMsg.max_bytes == 16 * 2**20
    assert PolicyMsg.max_bytes == 64 * 2**20
    assert AckMsg.max_bytes == StatsMsg.max_bytes == EvalResultMsg.max_bytes == 64 * 2**10
    payload = encode(policy())
    assert decode(payload, PolicyMsg, max_bytes=len(payload)) == policy()
    assert reason_of(payload, PolicyMsg, max_bytes=len(payload) - 1) == RejectReason.OVERSIZE


def test_encode_refuses_what_receivers_would_reject() -> None:
    with pytest.raises(ValueError, match="over the limit of 100"):
        encode(policy(), max_bytes=100)
    huge = np.zeros((17, 1024, 1024), np.uint8)
    with pytest.raises(ValueError, match="EpisodeMsg"):
        encode(episode(obs=Array.from_numpy(huge)))


# --- every reject reason --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "payload",
    [
        b"",
        b"\xc1",  # a byte msgpack never uses
        encode(ACK)[:-1],  # truncated
        encode(ACK) + b"\x00",  # trailing data
        b"\x81\xa1a\xd5\x05ab",  # ext type 5
        msgpack.packb({"a": msgpack.Timestamp(1)}),  # the predefined timestamp ext type
        msgpack.packb({1: 2}),  # non-string map key
        b"\x81\xa1a\xa2\xff\xfe",  # invalid UTF-8 string
        b"\x91" * 5000 + b"\x00",  # nested deeper than the unpacker allows
        msgpack.packb({"x": [0] * (codec.MAX_ARRAY_LEN + 1)}),
    ],
)
def test_not_msgpack(payload: bytes) -> None:
    assert reason_of(payload, AckMsg) == RejectReason.NOT_MSGPACK


@pytest.mark.parametrize("obj", [[1, 2], "ack", 7, None, b"\x01"])
def test_not_a_map(obj: object) -> None:
    assert reason_of(msgpack.packb(obj), AckMsg) == RejectReason.NOT_A_MAP


@pytest.mark.parametrize("version", [2, 0, True, 1.0, "1", None, ...])
def test_schema_version(version: object) -> None:
    payload = wire(ACK, schema_version=version)
    assert reason_of(payload, AckMsg) == RejectReason.SCHEMA_VERSION


def test_schema_version_wins_over_other_errors_and_is_checked_nested() -> None:
    payload = wire(ACK, schema_version=2, seq=-1, status="lost")
    assert reason_of(payload, AckMsg) == RejectReason.SCHEMA_VERSION

    class Wrapper(BaseModel):  # a record that embeds a message, like the learner's episode log
        model_config = ConfigDict(extra="forbid")
        max_bytes: ClassVar[int] = 1 << 20
        ack: AckMsg

    inner = msgpack.unpackb(wire(ACK, schema_version=2))
    assert reason_of(msgpack.packb({"ack": inner}), Wrapper) == RejectReason.SCHEMA_VERSION
    inner["schema_version"] = 1
    assert decode(msgpack.packb({"ack": inner}), Wrapper).ack == ACK


@pytest.mark.parametrize(
    ("msg", "changes"),
    [
        (ACK, {"extra": 1}),  # unknown field
        (ACK, {"seq": ...}),  # missing field
        (ACK, {"seq": "5"}),  # no coercion from text
        (ACK, {"seq": 5.0}),  # nor from float
        (ACK, {"seq": True}),  # nor from bool
        (ACK, {"status": "lost"}),
        (ACK, {"policy_version": None}),  # nil: an absent field is left out
        (episode(), {"terminated": 1}),
        (episode(), {"env_steps_per_s": "fast"}),
        (policy(), {"algo": "ppo"}),
        (policy(), {"fingerprint": "f" * 129}),
        (policy(), {"tensors": {}}),
        (eval_request(), {"targets": []}),
        (eval_request(), {"targets": list(range(1001))}),
    ],
)
def test_invalid(msg: BaseModel, changes: dict[str, Any]) -> None:
    assert reason_of(wire(msg, **changes), type(msg)) == RejectReason.INVALID


def _raw_array(array: Array, **changes: Any) -> dict[str, Any]:
    return array.model_dump() | changes


@pytest.mark.parametrize(
    "array",
    [
        {"dtype": "float32", "shape": [2, 2], "data": b"\x00" * 15},  # length mismatch
        {"dtype": "float16", "shape": [2], "data": b"\x00" * 4},
        {"dtype": "uint8", "shape": [1] * 6, "data": b"\x00"},
        {"dtype": "uint8", "shape": [-1], "data": b""},
        {"dtype": "uint8", "shape": [2], "data": "ab"},  # text, not bin
        {"dtype": "bool", "shape": [1], "data": b"\x07"},
        {"dtype": "uint8", "shape": [1], "data": b"\x00", "order": "F"},
        {"dtype": "uint8", "shape": [1]},
        [1, 2, 3],
    ],
)
def test_bad_array(array: object) -> None:
    assert reason_of(wire(episode(), actions=array), EpisodeMsg) == RejectReason.BAD_ARRAY
    tensors = {"w": array}
    assert reason_of(wire(policy(), tensors=tensors), PolicyMsg) == RejectReason.BAD_ARRAY


def test_lengths_of_eval_lists() -> None:
    payload = wire(eval_result(), returns=[1.0, 2.0])
    assert reason_of(payload, EvalResultMsg) == RejectReason.WRONG_SHAPE


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite(value: float) -> None:
    assert reason_of(wire(eval_result(), returns=[1.0, value, 0.0]), EvalResultMsg) == (
        RejectReason.NON_FINITE
    )
    assert reason_of(wire(STATS, env_steps_per_s=value), StatsMsg) == (RejectReason.NON_FINITE)


@pytest.mark.parametrize("kind", ["learner", "SIM", "", 1])
def test_unknown_worker_kind(kind: object) -> None:
    assert reason_of(wire(episode(), worker_kind=kind), EpisodeMsg) == (
        RejectReason.UNKNOWN_WORKER_KIND
    )
    assert reason_of(wire(STATS, worker_kind=kind), StatsMsg) == (RejectReason.UNKNOWN_WORKER_KIND)


@pytest.mark.parametrize("name", ["a/b", "", "x" * 65, "*", 3])
def test_bad_key_in_worker_id_or_run(name: object) -> None:
    assert reason_of(wire(ACK, worker_id=name), AckMsg) == RejectReason.BAD_KEY
    assert reason_of(wire(WELCOME, run=name), WelcomeMsg) == RejectReason.BAD_KEY


@pytest.mark.parametrize(
    ("msg", "changes"),
    [
        (ACK, {"seq": -1}),
        (ACK, {"seq": 2**63}),
        (episode(), {"env_steps_per_s": -0.5}),
        (eval_request(), {"targets": [0, -3]}),
        (STATS, {"resends": -1}),
    ],
)
def test_out_of_range(msg: BaseModel, changes: dict[str, Any]) -> None:
    assert reason_of(wire(msg, **changes), type(msg)) == RejectReason.OUT_OF_RANGE


def test_error_message_names_the_class_and_field() -> None:
    with pytest.raises(DecodeError, match=r"^out_of_range: AckMsg\.seq: .*greater than or equal"):
        decode(wire(ACK, seq=-1), AckMsg)


def test_messages_are_frozen_and_default_to_this_schema() -> None:
    ack = AckMsg(worker_id="w", seq=0, status="stored")
    assert ack.schema_version == SCHEMA_VERSION
    with pytest.raises(ValidationError):
        ack.seq = 3  # type: ignore[misc]
    with pytest.raises(ValidationError, match="schema_version"):
        AckMsg(schema_version=2, worker_id="w", seq=0, status="stored")


# --- receiver checks ------------------------------------------------------------------------------


def test_validate_episode_returns_the_arrays() -> None:
    msg = episode(steps=3)
    obs, actions, rewards = validate_episode(msg, SPEC)
    assert obs.shape == (4, 4, 5, 3) and obs.dtype == np.uint8
    assert actions.shape == (3, 2) and actions.dtype == np.float32
    np.testing.assert_array_equal(rewards, np.linspace(-1, 10, 3, dtype=np.float32))


def _episode_with(**arrays: np.ndarray) -> EpisodeMsg:
    return episode(**{name: Array.from_numpy(value) for name, value in arrays.items()})


@pytest.mark.parametrize(
    ("arrays", "reason"),
    [
        ({"obs": np.zeros((3, 4, 5, 3), np.float32)}, RejectReason.WRONG_DTYPE),
        ({"actions": np.zeros((2, 2), np.float64)}, RejectReason.WRONG_DTYPE),
        ({"rewards": np.zeros(2, np.int64)}, RejectReason.WRONG_DTYPE),
        ({"obs": np.zeros((3, 5, 4, 3), np.uint8)}, RejectReason.WRONG_SHAPE),  # H, W swapped
        ({"obs": np.zeros((2, 4, 5, 3), np.uint8)}, RejectReason.WRONG_SHAPE),  # T frames, not T+1
        ({"actions": np.zeros((2, 3), np.float32)}, RejectReason.WRONG_SHAPE),
        ({"actions": np.zeros((1, 2), np.float32)}, RejectReason.WRONG_SHAPE),
        ({"rewards": np.zeros((2, 1), np.float32)}, RejectReason.WRONG_SHAPE),
        (
            {
                "obs": np.zeros((1, 4, 5, 3), np.uint8),
                "actions": np.zeros((0, 2), np.float32),
                "rewards": np.zeros(0, np.float32),
            },
            RejectReason.WRONG_SHAPE,  # T == 0
        ),
        (
            {
                "obs": np.zeros((5, 4, 5, 3), np.uint8),
                "actions": np.zeros((4, 2), np.float32),
                "rewards": np.zeros(4, np.float32),
            },
            RejectReason.WRONG_SHAPE,  # T > max_steps
        ),
        ({"actions": np.array([[0, np.nan], [0, 0]], np.float32)}, RejectReason.NON_FINITE),
        ({"rewards": np.array([0, np.inf], np.float32)}, RejectReason.NON_FINITE),
        ({"actions": np.array([[0, 1.001], [0, 0]], np.float32)}, RejectReason.OUT_OF_RANGE),
        ({"actions": np.array([[0, 0], [-1.5, 0]], np.float32)}, RejectReason.OUT_OF_RANGE),
    ],
)
def test_validate_episode_rejects(arrays: dict[str, np.ndarray], reason: RejectReason) -> None:
    with pytest.raises(DecodeError) as info:
        validate_episode(_episode_with(**arrays), SPEC)
    assert info.value.reason == reason


def test_validate_episode_allows_round_off_at_the_action_bound() -> None:
    msg = _episode_with(actions=np.array([[1.0 + 5e-7, -1.0], [0.0, 1.0]], np.float32))
    validate_episode(msg, SPEC)


EXPECTED = {"actor.0.weight": (20, 16), "actor.0.bias": (20,)}


def test_validate_policy_returns_tensors() -> None:
    tensors = validate_policy(policy(), EXPECTED, fingerprint="icac-84x84-abc123")
    assert set(tensors) == set(EXPECTED)
    assert tensors["actor.0.weight"].shape == (20, 16)
    assert float(tensors["actor.0.weight"][3, 4]) == 0.5


@pytest.mark.parametrize(
    ("tensors", "reason"),
    [
        ({"actor.0.weight": np.zeros((20, 16), np.float32)}, RejectReason.INVALID),  # missing
        (
            {
                "actor.0.weight": np.zeros((20, 16), np.float32),
                "actor.0.bias": np.zeros(20, np.float32),
                "critic.w": np.zeros(1, np.float32),
            },
            RejectReason.INVALID,  # unexpected
        ),
        (
            {"actor.0.weight": np.zeros((16, 20), np.float32), "actor.0.bias": np.zeros(20)},
            RejectReason.WRONG_SHAPE,
        ),
        (
            {"actor.0.weight": np.zeros((20, 16)), "actor.0.bias": np.zeros(20, np.float32)},
            RejectReason.WRONG_DTYPE,
        ),
        (
            {
                "actor.0.weight": np.full((20, 16), np.nan, np.float32),
                "actor.0.bias": np.zeros(20, np.float32),
            },
            RejectReason.NON_FINITE,
        ),
    ],
)
def test_validate_policy_rejects(tensors: dict[str, np.ndarray], reason: RejectReason) -> None:
    msg = policy(tensors={name: Array.from_numpy(value) for name, value in tensors.items()})
    with pytest.raises(DecodeError) as info:
        validate_policy(msg, EXPECTED)
    assert info.value.reason == reason


def test_validate_policy_refuses_another_architecture() -> None:
    refused = r"architecture 'icac-84x84-abc123'.*'icac-32x64'"
    with pytest.raises(DecodeError, match=refused) as info:
        validate_policy(policy(), EXPECTED, fingerprint="icac-32x64")
    assert info.value.reason == RejectReason.FINGERPRINT


def test_validate_eval_result() -> None:
    request = eval_request()
    validate_eval_result(eval_result(), request)
    for bad in (
        eval_result(eval_id=5),
        eval_result(worker_id="sim-2"),
        eval_result(targets=[0, 1, 18]),
        eval_result(policy_version=8),
        eval_result(policy_version=10),
    ):
        with pytest.raises(DecodeError) as info:
            validate_eval_result(bad, request)
        assert info.value.reason == RejectReason.INVALID


def test_validate_key() -> None:
    keys = Keys("exp1")
    assert validate_key(keys, keys.episode("sim-0"), "episode", "sim-0") == "sim-0"
    for key, worker_id in [(keys.episode("sim-1"), "sim-0"), ("icac/exp1/episode/a/b", "a")]:
        with pytest.raises(DecodeError) as info:
            validate_key(keys, key, "episode", worker_id)
        assert info.value.reason == RejectReason.BAD_KEY
