"""Deep CACLA / Deep ICAC networks (Sec. 2.2, 3.1): the CAE encoder and decoder, value head, actor.

Images enter as uint8 NHWC (as on the wire and in the replay) and are turned into float NCHW in
[0, 1] by `to_float_nchw`, the only place where that happens.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal

import numpy as np
import torch
import torch._dynamo.exc
from torch import nn
from torch.nn import functional as F

from icac.agent.config import AgentConfig, CAEConfig, Device, Precision
from icac.agent.ddpg_networks import DDPGActor, DDPGCritic, uniform_linear

CPU = torch.device("cpu")


def to_float_nchw(
    obs: np.ndarray | torch.Tensor, channels_last: bool = False, device: torch.device | None = None
) -> torch.Tensor:
    """uint8 [N, H, W, C] → float32 [N, C, H, W] in [0, 1] (optionally channels_last memory).

    With `device`, the uint8 images are moved there first (a quarter of the float bytes).
    """
    obs = torch.as_tensor(obs)
    if obs.dtype != torch.uint8 or obs.dim() != 4:
        raise ValueError(
            f"expected uint8 NHWC images, got {obs.dtype} with shape {tuple(obs.shape)}"
        )
    x = obs.to(device, non_blocking=True).permute(0, 3, 1, 2).float().div_(255.0)
    return x.contiguous(
        memory_format=torch.channels_last if channels_last else torch.contiguous_format
    )


def to_device(array: np.ndarray, device: torch.device) -> torch.Tensor:
    """A numpy array as a tensor on `device` (shares memory when that is the CPU)."""
    return torch.from_numpy(array).to(device, non_blocking=True)


def cpu_has_native_bf16() -> bool:
    """True where the CPU computes bf16 natively (AMX tiles or AVX-512 BF16).

    Elsewhere (e.g. AVX2 only) bf16 convolutions are emulated and several times slower than fp32.
    """
    return torch.cpu._is_amx_tile_supported() or torch.cpu._is_avx512_bf16_supported()


def resolve_device(device: Device) -> torch.device:
    """ "auto" → cuda when torch.cuda.is_available(), else cpu; "cuda" without a GPU is an error."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device == "cuda" and not torch.cuda.is_available():
        raise ValueError(
            'agent.device is "cuda" but torch.cuda.is_available() is False (no GPU, no driver, '
            f'or a CPU-only torch {torch.__version__}); use device "cpu" or "auto"'
        )
    return torch.device(device)


def resolve_precision(precision: Precision, device: torch.device = CPU) -> Literal["fp32", "bf16"]:
    """ "auto" → "bf16" where `device` computes bf16 natively, else "fp32"; others unchanged.

    On cuda that is torch.cuda.is_bf16_supported() without emulation (Ampere and later).
    """
    if precision != "auto":
        return precision
    if device.type == "cuda":
        native = torch.cuda.is_bf16_supported(including_emulation=False)
    else:
        native = cpu_has_native_bf16()
    return "bf16" if native else "fp32"


def autocast(cfg: AgentConfig, device: torch.device) -> torch.autocast:
    """bf16 autocast on `device` (the learner's, resolved once) when cfg.precision resolves to
    "bf16" there, a no-op context otherwise."""
    enabled = resolve_precision(cfg.precision, device) == "bf16"
    return torch.autocast(device.type, dtype=torch.bfloat16, enabled=enabled)


class MaybeCompiled:
    """`fn` run through torch.compile when `enabled`; plain `fn` if compiling it fails.

    Compiling happens on the first call (minutes on a 2-core CPU): worth it for long runs only.
    A compiler failure (no C++ toolchain, an unsupported op, ...) is kept in `failure` and the
    call is redone eagerly, as is every later one.
    """

    def __init__(self, fn: Callable[..., object], enabled: bool) -> None:
        self.fn = fn
        self.compiled = torch.compile(fn) if enabled else None
        self.failure: str | None = None

    def __call__(self, *args: torch.Tensor) -> object:
        if self.compiled is not None:
            try:
                return self.compiled(*args)
            except torch._dynamo.exc.TorchDynamoException as err:
                self.failure, self.compiled = f"{type(err).__name__}: {err}", None
        return self.fn(*args)


def _conv_stack(in_ch: int, filters: tuple[int, ...], kernel: int) -> list[nn.Module]:
    """3×3 (kernel) convs, stride 1, zero padding keeping H×W, each followed by ReLU."""
    layers: list[nn.Module] = []
    for out_ch in filters:
        layers += [nn.Conv2d(in_ch, out_ch, kernel, stride=1, padding=kernel // 2), nn.ReLU()]
        in_ch = out_ch
    return layers


class Encoder(nn.Module):
    """f_ω: convs (cae.encoder_filters) → flatten → dense(phi_dim, ReLU or leaky) = φ_s."""

    def __init__(self, cae: CAEConfig, obs_shape: tuple[int, int, int]) -> None:
        super().__init__()
        h, w, c = obs_shape
        self.convs = nn.Sequential(*_conv_stack(c, cae.encoder_filters, cae.kernel_size))
        self.dense = nn.Linear(h * w * cae.encoder_filters[-1], cae.phi_dim)
        self.negative_slope = cae.phi_negative_slope

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Float NCHW images → φ [N, phi_dim]."""
        pre = self.dense(self.convs(x).flatten(1))
        if self.negative_slope == 0.0:
            return torch.relu(pre)
        return F.leaky_relu(pre, self.negative_slope)


class Decoder(nn.Module):
    """g_ω̃: dense(phi_dim → H·W·c, ReLU) → convs (cae.decoder_filters) → conv to C, sigmoid.

    c is the encoder's last filter count (the decoder mirrors the encoder). The sigmoid output
    is our choice (images live in [0, 1]); the paper does not name the output activation.
    """

    def __init__(self, cae: CAEConfig, obs_shape: tuple[int, int, int]) -> None:
        super().__init__()
        h, w, c = obs_shape
        self.hwc = (cae.encoder_filters[-1], h, w)
        self.dense = nn.Linear(cae.phi_dim, h * w * cae.encoder_filters[-1])
        convs = _conv_stack(cae.encoder_filters[-1], cae.decoder_filters, cae.kernel_size)
        last = nn.Conv2d(cae.decoder_filters[-1], c, cae.kernel_size, padding=cae.kernel_size // 2)
        self.convs = nn.Sequential(*convs, last)

    def forward(self, phi: torch.Tensor) -> torch.Tensor:
        """φ [N, phi_dim] → reconstructed float NCHW images in [0, 1]."""
        x = torch.relu(self.dense(phi)).view(-1, *self.hwc)
        return torch.sigmoid(self.convs(x))

    @torch.no_grad()
    def start_at_mean(self, x: torch.Tensor) -> None:
        """Set the last conv's bias to logit(per-channel mean of the float NCHW images x).

        The output then starts near the mean image instead of 0.5 grey (cae.output_bias).
        """
        mean = x.float().mean(dim=(0, 2, 3)).clamp(1e-3, 1.0 - 1e-3)
        self.convs[-1].bias.copy_(torch.logit(mean))


class ValueHead(nn.Module):
    """θV: φ → dense(hidden, ReLU) → 1 linear; V(φ_s) (Sec. 3.1)."""

    def __init__(self, phi_dim: int, hidden: int) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Linear(phi_dim, hidden), nn.ReLU(), nn.Linear(hidden, 1))

    def forward(self, phi: torch.Tensor) -> torch.Tensor:
        """φ [N, phi_dim] → V [N]."""
        return self.net(phi).squeeze(-1)


class Actor(nn.Module):
    """θAC: φ → dense(hidden, tanh) → |A| tanh; Ac(φ_s) in [−1, 1]^|A| (Sec. 3.1).

    `output_init` b draws the output layer uniform in ±b; None keeps PyTorch's default.
    """

    def __init__(
        self, phi_dim: int, hidden: int, action_dim: int, output_init: float | None = None
    ) -> None:
        super().__init__()
        first = nn.Linear(phi_dim, hidden)  # drawn first: the default init's seeded stream
        out = (
            nn.Linear(hidden, action_dim)
            if output_init is None
            else uniform_linear(hidden, action_dim, output_init)
        )
        self.net = nn.Sequential(first, nn.Tanh(), out, nn.Tanh())

    def forward(self, phi: torch.Tensor) -> torch.Tensor:
        """φ [N, phi_dim] → actions [N, |A|]."""
        return self.net(phi)


def place(module: nn.Module, device: torch.device, channels_last: bool = False) -> nn.Module:
    """Move `module` to `device` (in channels_last memory format if asked); returns it."""
    module.to(device)
    if channels_last:
        module.to(memory_format=torch.channels_last)
    return module


def cpu_state(value: Any) -> Any:
    """A state_dict (nested dicts, lists, tuples) with every tensor moved to the CPU.

    Tensors already on the CPU are returned as they are, not copied.
    """
    if isinstance(value, torch.Tensor):
        return value.cpu()
    if isinstance(value, dict):
        return {k: cpu_state(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return type(value)(cpu_state(v) for v in value)
    return value


def parts_state(owner: object, names: tuple[str, ...]) -> dict[str, Any]:
    """{name: owner.<name>.state_dict()} on the CPU, for the modules and optimisers `names`."""
    return cpu_state({n: getattr(owner, n).state_dict() for n in names})


def load_parts(owner: object, names: tuple[str, ...], state: dict[str, Any]) -> None:
    """Restore what `parts_state(owner, names)` returned; a part missing from `state` raises
    KeyError naming it (tensors follow the parameters' device)."""
    for n in names:
        getattr(owner, n).load_state_dict(state[n])


def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """θ' ← τθ + (1 − τ)θ' for every parameter (Sec. 2.1.1, 2.2; Alg. 1 line 16)."""
    with torch.no_grad():
        for t, s in zip(target.parameters(), source.parameters(), strict=True):
            t.lerp_(s, tau)


def count_params(module: nn.Module) -> int:
    """Number of learnable scalars in a module."""
    return sum(p.numel() for p in module.parameters())


def parameter_counts(
    cfg: AgentConfig, obs_shape: tuple[int, int, int], action_dim: int
) -> dict[str, int]:
    """Learnable parameters per network, to put beside the paper's Table 1.

    "critic" is the encoder plus the value head (Table 1's Deep CACLA/ICAC critic); the decoder is
    counted apart. DDPG's two towers come from `ddpg_networks`.
    """
    with torch.device("meta"):
        enc, dec = Encoder(cfg.cae, obs_shape), Decoder(cfg.cae, obs_shape)
        value = ValueHead(cfg.cae.phi_dim, cfg.heads.critic_hidden)
        actor = Actor(cfg.cae.phi_dim, cfg.heads.actor_hidden, action_dim)
        ddpg_actor = DDPGActor(cfg.ddpg, obs_shape, action_dim)
        ddpg_critic = DDPGCritic(cfg.ddpg, obs_shape, action_dim)
    counts = {
        "encoder": count_params(enc),
        "decoder": count_params(dec),
        "value_head": count_params(value),
        "actor": count_params(actor),
        "critic": count_params(enc) + count_params(value),
        "ddpg_actor": count_params(ddpg_actor),
        "ddpg_critic": count_params(ddpg_critic),
    }
    counts["total"] = counts["critic"] + counts["actor"]
    counts["total_with_decoder"] = counts["total"] + counts["decoder"]
    counts["ddpg_total"] = counts["ddpg_actor"] + counts["ddpg_critic"]
    return counts
