"""agent.device: resolution rules, and the device plumbing changing nothing on the CPU.

No GPU is needed: the cuda rules are checked with torch.cuda's availability patched; the learners
run their device code path with device "cpu" and are compared bit for bit with the default.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from icac.agent.cacla import CaclaLearner
from icac.agent.config import AgentConfig
from icac.agent.ddpg import DDPGLearner
from icac.agent.learner_core import LearnerCore
from icac.agent.networks import autocast, resolve_device, resolve_precision, to_float_nchw
from icac.agent.policy import fingerprint
from icac.agent.presets import preset
from icac.agent.replay import Batch
from icac.services.checkpoint import load_checkpoint, save_checkpoint
from icac.services.config import ConfigError, build_config

OBS = (12, 12, 3)
A = 2
CUDA = torch.device("cuda")


def gpu(monkeypatch: pytest.MonkeyPatch, *, available: bool, bf16: bool = False) -> list[bool]:
    """Pretend torch sees a GPU (or none); returns the including_emulation values asked for."""
    asked: list[bool] = []

    def is_bf16_supported(including_emulation: bool = True) -> bool:
        asked.append(including_emulation)
        return bf16

    monkeypatch.setattr(torch.cuda, "is_available", lambda: available)
    monkeypatch.setattr(torch.cuda, "is_bf16_supported", is_bf16_supported)
    return asked


def tiny(algo: str, **kw: Any) -> AgentConfig:
    cfg = AgentConfig(algo=algo, **kw)
    cfg.cae.encoder_filters, cfg.cae.decoder_filters = (4, 4, 2), (4, 4, 4)
    cfg.ddpg.conv_filters, cfg.ddpg.fc_hidden = (4, 4, 4), 16
    return cfg


def make_batch(seed: int, n: int = 6) -> Batch:
    rng = np.random.default_rng(seed)
    return Batch(
        indices=np.arange(n),
        weights=rng.uniform(0.5, 1.0, n).astype(np.float32),
        obs=rng.integers(0, 256, (n, *OBS), dtype=np.uint8),
        actions=rng.uniform(-1, 1, (n, A)).astype(np.float32),
        rewards=rng.normal(size=n).astype(np.float32),
        next_obs=rng.integers(0, 256, (n, *OBS), dtype=np.uint8),
        dones=(rng.uniform(size=n) < 0.3).astype(np.float32),
    )


def learner(cfg: AgentConfig) -> CaclaLearner | DDPGLearner:
    torch.manual_seed(0)
    return (DDPGLearner if cfg.algo == "ddpg" else CaclaLearner)(cfg, OBS, A)


def tensors(tree: Any) -> list[torch.Tensor]:
    """Every tensor in a nested state_dict."""
    if isinstance(tree, torch.Tensor):
        return [tree]
    if isinstance(tree, dict):
        return [t for v in tree.values() for t in tensors(v)]
    if isinstance(tree, list | tuple):
        return [t for v in tree for t in tensors(v)]
    return []


def test_auto_is_cuda_only_where_torch_sees_a_gpu(monkeypatch: pytest.MonkeyPatch) -> None:
    assert resolve_device("cpu") == torch.device("cpu")
    gpu(monkeypatch, available=False)
    assert resolve_device("auto") == torch.device("cpu")
    gpu(monkeypatch, available=True)
    assert resolve_device("auto") == CUDA
    assert resolve_device("cuda") == CUDA


def test_cuda_without_a_gpu_says_what_to_do(monkeypatch: pytest.MonkeyPatch) -> None:
    gpu(monkeypatch, available=False)
    with pytest.raises(ValueError, match=r'"cuda".*is_available\(\) is False.*"cpu" or "auto"'):
        resolve_device("cuda")
    with pytest.raises(ValueError, match='"cpu" or "auto"'):
        CaclaLearner(tiny("cacla", device="cuda"), OBS, A)


@pytest.mark.parametrize("bf16", [False, True])
def test_precision_auto_on_cuda_asks_for_native_bf16(
    monkeypatch: pytest.MonkeyPatch, bf16: bool
) -> None:
    asked = gpu(monkeypatch, available=True, bf16=bf16)
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: not bf16)  # CPU disagrees
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: not bf16)
    assert resolve_precision("auto", CUDA) == ("bf16" if bf16 else "fp32")
    assert asked == [False]  # emulated bf16 (pre-Ampere) does not count
    assert resolve_precision("fp32", CUDA) == "fp32"
    assert resolve_precision("auto") == ("fp32" if bf16 else "bf16")  # the CPU rule by default


def test_autocast_follows_the_device(monkeypatch: pytest.MonkeyPatch) -> None:
    gpu(monkeypatch, available=True, bf16=True)

    def ctx(**kw: str) -> torch.autocast:
        cfg = AgentConfig(**kw)
        return autocast(cfg, resolve_device(cfg.device))

    c = ctx(device="auto", precision="bf16")
    assert (c.device, c.fast_dtype, c._enabled) == ("cuda", torch.bfloat16, True)
    assert not ctx(device="cuda", precision="fp32")._enabled
    assert ctx(device="cpu", precision="bf16").device == "cpu"


def test_to_float_nchw_on_the_cpu_device_is_unchanged() -> None:
    obs = np.random.default_rng(0).integers(0, 256, (3, *OBS), dtype=np.uint8)
    for cl in (False, True):
        ref = to_float_nchw(obs, cl)
        got = to_float_nchw(obs, cl, torch.device("cpu"))
        assert torch.equal(got, ref) and got.stride() == ref.stride()


@pytest.mark.parametrize("algo", ["cacla", "ddpg"])
@pytest.mark.parametrize("channels_last", [False, True])
def test_device_cpu_updates_bit_identical_to_the_default(
    monkeypatch: pytest.MonkeyPatch, algo: str, channels_last: bool
) -> None:
    gpu(monkeypatch, available=False)  # the default "auto" resolves to the CPU, as here
    assert AgentConfig().device == "auto"
    a = learner(tiny(algo, channels_last=channels_last))
    b = learner(tiny(algo, channels_last=channels_last, device="cpu"))
    assert a.device == b.device == torch.device("cpu")
    for seed in range(3):
        td_a, m_a = a.update(make_batch(seed))
        td_b, m_b = b.update(make_batch(seed))
        assert isinstance(td_b, np.ndarray) and td_b.dtype == np.float32
        assert all(type(v) is float for v in m_b.values())
        np.testing.assert_array_equal(td_a, td_b)
        assert m_a == m_b
    state_a, state_b = a.state_dict(), b.state_dict()
    assert all(t.device.type == "cpu" for t in tensors(state_b))
    for ta, tb in zip(tensors(state_a), tensors(state_b), strict=True):
        assert torch.equal(ta, tb)
    if isinstance(b, CaclaLearner):
        obs = make_batch(9).obs
        phi = b.phi(obs)
        assert isinstance(phi, np.ndarray) and phi.dtype == np.float32
        np.testing.assert_array_equal(phi, a.phi(obs))
        np.testing.assert_array_equal(b.reconstruct(obs), a.reconstruct(obs))


@pytest.mark.parametrize("algo", ["cacla", "ddpg"])
def test_checkpoint_round_trip_restores_the_next_update(algo: str, tmp_path: Path) -> None:
    a = learner(tiny(algo, device="cpu"))
    for seed in range(2):
        a.update(make_batch(seed))
    save_checkpoint(tmp_path, {"algo": a.state_dict()})
    torch.manual_seed(5)  # other initial weights: only the loaded state counts
    b = (DDPGLearner if algo == "ddpg" else CaclaLearner)(tiny(algo, device="cpu"), OBS, A)
    b.load_state_dict(load_checkpoint(tmp_path)["algo"])
    for opt in (b.actor_opt, b.critic_opt):  # optimiser state follows its parameters
        for p, st in opt.state.items():
            assert st["exp_avg"].device == p.device and st["exp_avg"].dtype == p.dtype
    td_a, m_a = a.update(make_batch(7))
    td_b, m_b = b.update(make_batch(7))
    np.testing.assert_array_equal(td_a, td_b)
    assert m_a == m_b


def test_policy_snapshot_is_cpu_numpy_and_fingerprint_ignores_the_device(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    gpu(monkeypatch, available=False)
    cfg = tiny("cacla", device="cpu")
    snap = LearnerCore(cfg, OBS, A).policy_snapshot()
    assert snap.tensors and all(
        isinstance(v, np.ndarray) and v.dtype == np.float32 and v.flags.c_contiguous
        for v in snap.tensors.values()
    )
    default = LearnerCore(tiny("cacla"), OBS, A).policy_snapshot()
    assert default.fingerprint == snap.fingerprint
    for k, v in snap.tensors.items():
        np.testing.assert_array_equal(v, default.tensors[k])
    fps = {fingerprint(cfg.model_copy(update={"device": d}), OBS, A) for d in ("cpu", "cuda")}
    assert fps == {snap.fingerprint}


@pytest.mark.parametrize(
    ("available", "bf16", "device", "precision"),
    [(False, True, "cpu", "fp32"), (True, True, "cuda", "bf16"), (True, False, "cuda", "fp32")],
)
def test_build_config_records_the_resolved_device(
    monkeypatch: pytest.MonkeyPatch,
    tmp_path: Path,
    available: bool,
    bf16: bool,
    device: str,
    precision: str,
) -> None:
    gpu(monkeypatch, available=available, bf16=bf16)
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: False)
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: False)
    auto = tmp_path / "auto.json"
    auto.write_text(json.dumps({"agent": {"precision": "auto"}}))
    cfg = build_config(
        preset_name="quick", env="reach", reward="dense", algo="icac", seed=0, config_file=auto
    )
    assert (cfg.agent.device, cfg.agent.precision) == (device, precision)
    assert json.loads(cfg.to_json())["agent"]["device"] == device
    for name, env in (("paper", "reach"), ("tiny", "dot")):  # fp32 presets: only the device
        plain = build_config(preset_name=name, env=env, reward="dense", algo="icac", seed=0)
        assert (plain.agent.device, plain.agent.precision) == (device, "fp32")


def test_build_config_rejects_cuda_without_a_gpu(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    gpu(monkeypatch, available=False)
    path = tmp_path / "cfg.json"
    path.write_text(json.dumps({"agent": {"device": "cuda"}}))
    kw: dict[str, Any] = {"env": "reach", "reward": "dense", "algo": "icac", "seed": 0}
    with pytest.raises(ConfigError, match='use device "cpu" or "auto"'):
        build_config(preset_name="paper", config_file=path, **kw)
    path.write_text(json.dumps({"agent": {"device": "cpu"}}))
    assert build_config(preset_name="paper", config_file=path, **kw).agent.device == "cpu"


def test_presets_leave_the_device_to_auto() -> None:
    assert {preset(p, "reach").device for p in ("paper", "quick", "tiny")} == {"auto"}
