"""The Deep CACLA update (Sec. 2.2, Alg. 1 lines 13–16); Deep ICAC is the same with r = Eq. 11.

One minibatch update: the target value (Eq. 6, target encoder ω' and head θV'), one Adam step on
L_c + L_v (Eqs. 5, 6) for (ω, ω̃, θV) with PER importance weights, the CACLA actor step (Eq. 7) on
the detached φ of the samples with δ > 0 only (δ less the annealed r_int with
`optim.actor_delta` "extrinsic", and no failed start step with `optim.actor_start_steps`
"rewarded": variants), and the soft target update.
"""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from icac.agent.config import AgentConfig
from icac.agent.networks import (
    Actor,
    Decoder,
    Encoder,
    MaybeCompiled,
    ValueHead,
    autocast,
    load_parts,
    parts_state,
    place,
    resolve_device,
    soft_update,
    to_device,
    to_float_nchw,
)
from icac.agent.policy import PixelPolicy, cacla_policy

if TYPE_CHECKING:
    from icac.agent.replay import Batch

_PARTS = (  # what a checkpoint holds besides var_δ
    "encoder",
    "decoder",
    "value",
    "actor",
    "target_encoder",
    "target_value",
    "critic_opt",
    "actor_opt",
)


class CaclaLearner:
    """Networks, targets and optimisers of Deep CACLA / Deep ICAC, and their update."""

    def __init__(self, cfg: AgentConfig, obs_shape: tuple[int, int, int], action_dim: int) -> None:
        self.cfg = cfg
        self.device = resolve_device(cfg.device)  # nets are built on the CPU (seeded), then moved
        cl = cfg.channels_last
        self.encoder = place(Encoder(cfg.cae, obs_shape), self.device, cl)  # ω
        self.decoder = place(Decoder(cfg.cae, obs_shape), self.device, cl)  # ω̃
        self.value = place(ValueHead(cfg.cae.phi_dim, cfg.heads.critic_hidden), self.device)  # θV
        self.actor = place(  # θAC
            Actor(cfg.cae.phi_dim, cfg.heads.actor_hidden, action_dim, cfg.heads.actor_output_init),
            self.device,
        )
        self.target_encoder = copy.deepcopy(self.encoder).requires_grad_(False)  # ω'
        self.target_value = copy.deepcopy(self.value).requires_grad_(False)  # θV'
        critic_params = [
            *self.encoder.parameters(),
            *self.decoder.parameters(),
            *self.value.parameters(),
        ]
        self.critic_opt = torch.optim.Adam(critic_params, lr=cfg.optim.lr_critic, foreach=True)
        self.actor_opt = torch.optim.Adam(
            self.actor.parameters(), lr=cfg.optim.lr_actor, foreach=True
        )
        self.policy: PixelPolicy = cacla_policy(self.encoder, self.actor)
        self.td_var: torch.Tensor | None = None  # var_δ of CACLA+Var (optim.actor_rule)
        self._target_v = MaybeCompiled(self._target_v_eager, cfg.compile)
        self._critic_terms = MaybeCompiled(self._critic_terms_eager, cfg.compile)

    def images(self, obs: np.ndarray) -> torch.Tensor:
        """uint8 NHWC → float NCHW in [0, 1] on the learner's device, in its memory format."""
        return to_float_nchw(obs, self.cfg.channels_last, self.device)

    def td_target(
        self, rewards: torch.Tensor, next_x: torch.Tensor, dones: torch.Tensor
    ) -> torch.Tensor:
        """Eq. 6 target: y = r + γ(1 − done)·V'(φ'(s')) with the target encoder and head."""
        with torch.no_grad():
            v_next = self._target_v(next_x)
        return rewards + self.cfg.optim.gamma * (1.0 - dones) * v_next

    def _target_v_eager(self, next_x: torch.Tensor) -> torch.Tensor:
        """V'(φ'(s')) in fp32: the encoder may run under bf16 autocast, the head never does."""
        with autocast(self.cfg, self.device):
            phi_next = self.target_encoder(next_x)
        return self.target_value(phi_next.float())

    def critic_step(
        self, x: torch.Tensor, y: torch.Tensor, weights: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, dict[str, float]]:
        """Alg. 1 line 14: one Adam step on Σ_i w_i [λ·L_c,i + L_v,i] / B for (ω, ω̃, θV).

        Returns φ(s) detached, δ = y − V(φ(s)) (before the step) and the loss terms.
        """
        if self.cfg.cae.output_bias == "data_mean" and not self.critic_opt.state:
            self.decoder.start_at_mean(x)  # before the first Adam step only (cae.output_bias)
        phi, loss_c, td = self._critic_terms(x, y)
        loss_v = td.pow(2)  # Eq. 6
        lam = self.cfg.cae.recon_weight
        loss = (weights * (lam * loss_c + loss_v)).mean()  # PER importance weights w_i
        self.critic_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.critic_opt.step()
        terms = {"loss_c": loss_c.mean().item(), "loss_v": loss_v.mean().item()}
        return phi.detach(), td.detach(), terms

    def _critic_terms_eager(
        self, x: torch.Tensor, y: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """φ(s), the reconstruction loss L_c per sample (Eq. 5) and δ = y − V(φ(s)), in fp32.

        Only the encoder and decoder may run under bf16 autocast: V in bf16 keeps 8 bits, so at
        V ≈ 8 it steps by 0.06, about one step's worth of discounting of a sparse reward of 10,
        and δ's sign, which picks CACLA's samples, would be rounding.
        """
        with autocast(self.cfg, self.device):
            phi = self.encoder(x)
            recon = self.decoder(phi)
        phi = phi.float()
        loss_c = (recon.float() - x).pow(2).flatten(1).mean(1)  # Eq. 5, mean over pixels
        return phi, loss_c, y - self.value(phi)

    def actor_step(
        self,
        phi: torch.Tensor,
        actions: torch.Tensor,
        td: torch.Tensor,
        eligible: torch.Tensor | None = None,
    ) -> float:
        """Alg. 1 line 15, Eq. 7: Adam step on mean w·‖a_t − Ac(φ)‖² over samples with δ > 0
        (and `eligible`, a bool mask, where given).

        w is 1 (CACLA) or CACLA+Var's ⌈δ/√var_δ⌉ (`actor_weights`). φ is detached, so the
        encoder is fixed; with no such sample there is no step (returns 0).
        """
        weights = self.actor_weights(td)
        positive = td > 0 if eligible is None else (td > 0) & eligible
        if not bool(positive.any()):
            return 0.0
        pred = self.actor(phi[positive])  # fp32, as the value head
        miss = (actions[positive] - pred).pow(2).sum(1)
        loss = (weights[positive] * miss).mean()  # Eq. 7
        self.actor_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.actor_opt.step()
        return loss.item()

    def actor_td(self, td: torch.Tensor, batch: Batch) -> torch.Tensor:
        """The δ the actor's step sees: δ ("total"), or δ − the annealed r_int ("extrinsic")."""
        if self.cfg.optim.actor_delta == "total" or batch.bonuses is None:
            return td
        return td - to_device(batch.bonuses, self.device)

    def actor_eligible(self, batch: Batch) -> torch.Tensor | None:
        """The samples the actor may learn from: all (None), or with `optim.actor_start_steps`
        "rewarded" all but the start steps' transitions with r_ext ≤ 0."""
        if self.cfg.optim.actor_start_steps == "all" or batch.uniform is None:
            return None
        bonuses = 0.0 if batch.bonuses is None else batch.bonuses
        failed_start = batch.uniform & (batch.rewards - bonuses <= 0.0)  # r_ext = r − bonus
        return to_device(~failed_start, self.device)

    def actor_weights(self, td: torch.Tensor) -> torch.Tensor:
        """Eq. 4's weight per sample: 1 for "cacla"; ⌈δ/√var_δ⌉ for "cacla_var", with var_δ
        the running mean of the minibatches' mean δ² (starting at the first one's)."""
        if self.cfg.optim.actor_rule == "cacla":
            return torch.ones_like(td)
        batch_var = td.pow(2).mean()
        self.td_var = (
            batch_var
            if self.td_var is None
            else torch.lerp(self.td_var, batch_var, self.cfg.optim.td_var_rate)
        )
        return torch.ceil(td / self.td_var.sqrt().clamp(min=1e-8))

    def soft_update_targets(self) -> None:
        """Alg. 1 line 16: θV' ← τθV + (1 − τ)θV', ω' ← τω + (1 − τ)ω'."""
        soft_update(self.target_value, self.value, self.cfg.optim.tau)
        soft_update(self.target_encoder, self.encoder, self.cfg.optim.tau)

    def update(self, batch: Batch) -> tuple[np.ndarray, dict[str, float]]:
        """Alg. 1 lines 13–16 on a sampled minibatch; returns δ (new priorities) and metrics."""
        x, next_x = self.images(batch.obs), self.images(batch.next_obs)
        rewards, dones = to_device(batch.rewards, self.device), to_device(batch.dones, self.device)
        y = self.td_target(rewards, next_x, dones)
        phi, td, terms = self.critic_step(x, y, to_device(batch.weights, self.device))
        loss_a = self.actor_step(
            phi,
            to_device(batch.actions, self.device),
            self.actor_td(td, batch),
            self.actor_eligible(batch),
        )
        self.soft_update_targets()
        metrics = {
            **terms,
            "loss_a": loss_a,
            "td_abs_mean": td.abs().mean().item(),
            "td_pos_frac": (td > 0).float().mean().item(),
            "v_target_mean": y.mean().item(),
        }
        return td.cpu().numpy(), metrics

    def phi(self, obs: np.ndarray) -> np.ndarray:
        """φ of uint8 NHWC frames with the current encoder, fp32, no gradients."""
        with torch.no_grad():
            return self.encoder(self.images(obs)).cpu().numpy()

    def reconstruct(self, obs: np.ndarray) -> np.ndarray:
        """uint8 NHWC reconstructions g(φ(s)) of uint8 NHWC frames (for visualisation)."""
        with torch.no_grad():
            recon = self.decoder(self.encoder(self.images(obs)))
        return (recon.permute(0, 2, 3, 1) * 255.0).round().to(torch.uint8).cpu().numpy()

    def state_dict(self) -> dict[str, Any]:
        """Networks, targets, optimiser states and var_δ, as CPU tensors (loadable anywhere)."""
        state = parts_state(self, _PARTS)
        state["td_var"] = None if self.td_var is None else self.td_var.detach().cpu().clone()
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what `state_dict` returned (on any device: tensors follow the parameters)."""
        load_parts(self, _PARTS, state)
        td_var = state.get("td_var")  # older checkpoints omit a var_δ not yet set
        self.td_var = None if td_var is None else td_var.to(self.device)
