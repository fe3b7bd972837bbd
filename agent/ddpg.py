"""DDPG from pixels (Lillicrap et al. 2016; Sec. 2.1.1) with proportional PER, the paper's baseline.

Critic: y = r + γ(1 − done)·Q'(s', μ'(s')), loss Σ_i w_i (y_i − Q(s_i, a_i))² / B (Eq. 2 with PER
importance weights), L2 weight decay. Actor: the sampled policy gradient of Eq. 3, i.e. minimise
−mean Q(s, μ(s)). Target actor and critic follow with soft updates.
"""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from icac.agent.config import AgentConfig
from icac.agent.ddpg_networks import DDPGActor, DDPGCritic
from icac.agent.networks import (
    MaybeCompiled,
    autocast,
    load_parts,
    parts_state,
    place,
    resolve_device,
    soft_update,
    to_device,
    to_float_nchw,
)
from icac.agent.policy import PixelPolicy

if TYPE_CHECKING:
    from icac.agent.replay import Batch

_PARTS = ("actor", "critic", "target_actor", "target_critic", "actor_opt", "critic_opt")


class DDPGLearner:
    """Actor, critic, their targets and optimisers, and the DDPG update."""

    def __init__(self, cfg: AgentConfig, obs_shape: tuple[int, int, int], action_dim: int) -> None:
        self.cfg = cfg
        self.device = resolve_device(cfg.device)  # nets are built on the CPU (seeded), then moved
        cl = cfg.channels_last
        self.actor = place(DDPGActor(cfg.ddpg, obs_shape, action_dim), self.device, cl)  # θμ
        self.critic = place(DDPGCritic(cfg.ddpg, obs_shape, action_dim), self.device, cl)  # θQ
        self.target_actor = copy.deepcopy(self.actor).requires_grad_(False)  # θμ'
        self.target_critic = copy.deepcopy(self.critic).requires_grad_(False)  # θQ'
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.ddpg.lr_actor)
        self.critic_opt = torch.optim.Adam(
            self.critic.parameters(),
            lr=cfg.ddpg.lr_critic,
            weight_decay=cfg.ddpg.critic_weight_decay,  # L2 on θQ (Lillicrap et al.)
        )
        self.policy = PixelPolicy(self.actor)
        self._q_next = MaybeCompiled(self._q_next_eager, cfg.compile)
        self._q = MaybeCompiled(self._q_eager, cfg.compile)
        self._q_of_mu = MaybeCompiled(self._q_of_mu_eager, cfg.compile)

    def td_target(
        self, rewards: torch.Tensor, next_x: torch.Tensor, dones: torch.Tensor
    ) -> torch.Tensor:
        """y = r + γ(1 − done)·Q'(s', μ'(s')) (Sec. 2.1.1)."""
        with torch.no_grad():
            q_next = self._q_next(next_x)
        return rewards + self.cfg.optim.gamma * (1.0 - dones) * q_next

    def _q_next_eager(self, next_x: torch.Tensor) -> torch.Tensor:
        """Q'(s', μ'(s')) in fp32 (the forward pass may run under bf16 autocast)."""
        with autocast(self.cfg, self.device):
            return self.target_critic(next_x, self.target_actor(next_x)).float()

    def _q_eager(self, x: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Q(s, a) in fp32."""
        with autocast(self.cfg, self.device):
            return self.critic(x, actions).float()

    def _q_of_mu_eager(self, x: torch.Tensor) -> torch.Tensor:
        """Q(s, μ(s)) in fp32."""
        with autocast(self.cfg, self.device):
            return self.critic(x, self.actor(x)).float()

    def critic_step(
        self, x: torch.Tensor, actions: torch.Tensor, y: torch.Tensor, weights: torch.Tensor
    ) -> tuple[torch.Tensor, float]:
        """Eq. 2 with PER weights: one Adam step on Σ_i w_i (y_i − Q(s_i, a_i))² / B; returns δ."""
        td = y - self._q(x, actions)
        loss = (weights * td.pow(2)).mean()
        self.critic_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.critic_opt.step()
        return td.detach(), td.pow(2).mean().item()

    def actor_step(self, x: torch.Tensor) -> float:
        """Eq. 3: ascend Q(s, μ(s)) in θμ (the critic's gradient is computed but not applied)."""
        loss = -self._q_of_mu(x).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.actor_opt.step()
        return loss.item()

    def soft_update_targets(self) -> None:
        """θQ' ← τθQ + (1 − τ)θQ', θμ' ← τθμ + (1 − τ)θμ'."""
        soft_update(self.target_critic, self.critic, self.cfg.optim.tau)
        soft_update(self.target_actor, self.actor, self.cfg.optim.tau)

    def update(self, batch: Batch) -> tuple[np.ndarray, dict[str, float]]:
        """One DDPG update on a sampled minibatch; returns δ (new priorities) and metrics."""
        dev, cl = self.device, self.cfg.channels_last
        x, next_x = to_float_nchw(batch.obs, cl, dev), to_float_nchw(batch.next_obs, cl, dev)
        rewards, dones = to_device(batch.rewards, dev), to_device(batch.dones, dev)
        y = self.td_target(rewards, next_x, dones)
        actions, weights = to_device(batch.actions, dev), to_device(batch.weights, dev)
        td, loss_q = self.critic_step(x, actions, y, weights)
        loss_mu = self.actor_step(x)
        self.soft_update_targets()
        metrics = {
            "loss_q": loss_q,
            "loss_a": loss_mu,
            "td_abs_mean": td.abs().mean().item(),
            "v_target_mean": y.mean().item(),
        }
        return td.cpu().numpy(), metrics

    def state_dict(self) -> dict[str, Any]:
        """Networks, targets and optimiser states, as CPU tensors (loadable on any device)."""
        return parts_state(self, _PARTS)

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what `state_dict` returned (on any device: tensors follow the parameters)."""
        load_parts(self, _PARTS, state)
