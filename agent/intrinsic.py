"""Deep ICAC's intrinsic reward (Sec. 2.3.1): local predictors on ITM regions, learning progress
(Eq. 9), r_int = LP + e_per (Eq. 10), normalised into [0, 1], and its annealing (Eq. 11).

All torch work is float32 on the CPU; nothing keeps an autograd graph past one predictor step.
"""

from __future__ import annotations

import copy

import numpy as np
import torch
from torch import nn

from icac.agent.config import IntrinsicConfig, ITMConfig
from icac.agent.itm import ITM


class LocalPredictor(nn.Module):
    """P(φ_t, a_t) ≈ φ_{t+1}: (φ ⊕ a) → hidden tanh → φ linear, trained online with its own Adam."""

    def __init__(self, phi_dim: int, action_dim: int, hidden: int, lr: float, seed: int) -> None:
        super().__init__()
        generator = torch.Generator().manual_seed(seed)
        layers = [
            nn.utils.skip_init(nn.Linear, phi_dim + action_dim, hidden),
            nn.utils.skip_init(nn.Linear, hidden, phi_dim),
        ]
        for layer in layers:  # PyTorch's default Linear init, drawn from our generator
            bound = layer.in_features**-0.5
            nn.init.uniform_(layer.weight, -bound, bound, generator=generator)
            nn.init.uniform_(layer.bias, -bound, bound, generator=generator)
        self.net = nn.Sequential(layers[0], nn.Tanh(), layers[1])
        self.optimizer = torch.optim.Adam(self.parameters(), lr=lr)

    def forward(self, phi: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([phi, action], dim=-1))

    def error_and_train(self, phi: np.ndarray, a: np.ndarray, phi_next: np.ndarray) -> float:
        """e = ‖P(φ_t, a_t) − φ_{t+1}‖ before the update, then one Adam step on e²."""
        phi, a, phi_next = (torch.as_tensor(v, dtype=torch.float32) for v in (phi, a, phi_next))
        residual = self(phi, a) - phi_next
        loss = residual.pow(2).sum()
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        return float(loss.detach().sqrt())


def learning_progress(errors: np.ndarray, mu: int, lag: int) -> float:
    """Eq. 9: LP = |⟨e⟩_t − ⟨e⟩_{t−T}|, ⟨e⟩ = mean of μ consecutive errors of one predictor.

    ⟨e⟩_t averages the last μ errors (the newest included), ⟨e⟩_{t−T} the μ errors ending T
    predictions earlier. LP is 0 until the predictor has made μ + T predictions.
    """
    errors = np.asarray(errors, dtype=np.float64)
    if len(errors) < mu + lag:
        return 0.0
    recent = errors[-mu:].mean()
    earlier = errors[len(errors) - lag - mu : len(errors) - lag].mean()
    return float(abs(recent - earlier))


class IntrinsicMotivation:
    """The ITM, one predictor per node (keyed by its stable id) and the reward bookkeeping."""

    def __init__(
        self,
        cfg: IntrinsicConfig,
        itm_cfg: ITMConfig,
        phi_dim: int,
        action_dim: int,
        seed: int,
    ) -> None:
        self.cfg = cfg
        self.phi_dim = phi_dim
        self.action_dim = action_dim
        self.seed = seed
        self.itm = ITM(
            itm_cfg.e_max,
            adapt_rate=itm_cfg.adapt_rate,
            remove_close_second=itm_cfg.remove_close_second,
        )
        self.predictors: dict[int, LocalPredictor] = {}
        self._errors: dict[int, np.ndarray] = {}  # per node id: its last μ + T prediction errors
        self._raw_min = np.inf  # running range of r_raw for the [0, 1] normalisation
        self._raw_max = -np.inf
        self._t = 0  # t of Eq. 11: transitions (or episodes) annealed so far

    @property
    def num_nodes(self) -> int:
        return len(self.itm)

    def error_histories(self) -> dict[int, np.ndarray]:
        """Read-only views of each node's recent prediction errors (newest last), by node id."""
        views = {}
        for node_id, errors in self._errors.items():
            view = errors.view()
            view.flags.writeable = False
            views[node_id] = view
        return views

    def episode_rewards(self, phis: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """r_int for one episode, in order: phis [T+1, d] (φ_0..φ_T), actions [T, A] → float32 [T].

        Each step adapts the map to φ_t, trains the predictor of φ_t's node on (φ_t, a_t) → φ_{t+1}
        and scores LP + e_per; the last state φ_T adapts the map as well.
        """
        phis, actions = self._check_episode(phis, actions)
        rewards = np.empty(len(actions), dtype=np.float32)
        for t in range(len(actions)):
            n = self._adapt_map(phis[t])
            node_id = int(self.itm.ids[n])
            error = self._predictor(node_id).error_and_train(phis[t], actions[t], phis[t + 1])
            history = np.append(self._errors[node_id], error)[
                -(self.cfg.window_mu + self.cfg.lag_T) :
            ]
            self._errors[node_id] = history
            lp = learning_progress(history, self.cfg.window_mu, self.cfg.lag_T)  # Eq. 9
            e_per = float(np.linalg.norm(phis[t] - self.itm.nodes[n]))
            rewards[t] = self._normalise(lp + e_per)  # Eq. 10, then into [0, 1]
        self._adapt_map(phis[-1])
        return rewards

    def anneal(self, r_ext: np.ndarray, r_int: np.ndarray) -> np.ndarray:
        """Eq. 11: r = r_ext + r_int / (1 + D·t) for one episode (r_int times `cfg.scale`).

        t is Alg. 1's step t = 1..T of the transition in its episode ("step": r_int is annealed
        within each episode, never across training), or counts the transitions annealed before
        each one ("transition") or the episodes before this one ("episode"), and advances.
        """
        r_ext = np.asarray(r_ext, dtype=np.float64)
        r_int = np.asarray(r_int, dtype=np.float64)
        if r_ext.ndim != 1 or r_ext.shape != r_int.shape:
            raise ValueError(
                f"r_ext and r_int must be equal 1-D shapes: {r_ext.shape}, {r_int.shape}"
            )
        if self.cfg.decay_unit == "transition":
            t = self._t + np.arange(len(r_ext))
            self._t += len(r_ext)
        elif self.cfg.decay_unit == "episode":
            t = np.full(len(r_ext), self._t)
            self._t += 1
        else:
            t = np.arange(1, len(r_ext) + 1)
        bonus = self.cfg.scale * r_int / (1.0 + self.cfg.decay_D * t)
        return (r_ext + bonus).astype(np.float32)  # Eq. 11

    def state_dict(self) -> dict:
        """ITM, predictor weights and Adam states, error histories, normaliser and t (copies)."""
        return {
            "itm": self.itm.state_dict(),
            "predictors": {
                i: {
                    "model": copy.deepcopy(p.state_dict()),
                    "optimizer": copy.deepcopy(p.optimizer.state_dict()),
                }
                for i, p in self.predictors.items()
            },
            "errors": {i: e.copy() for i, e in self._errors.items()},
            "raw_min": self._raw_min,
            "raw_max": self._raw_max,
            "t": self._t,
        }

    def load_state_dict(self, d: dict) -> None:
        """Restore a `state_dict` taken from an object built with the same dimensions."""
        if set(d["predictors"]) != set(d["errors"]):
            raise ValueError("intrinsic state: predictors and error histories name different nodes")
        self.itm.load_state_dict(d["itm"])
        self.predictors, self._errors = {}, {}
        for node_id, saved in d["predictors"].items():
            predictor = self._predictor(int(node_id))
            predictor.load_state_dict(saved["model"])
            # Adam keeps the loaded tensors and updates them in place: give it its own copy.
            predictor.optimizer.load_state_dict(copy.deepcopy(saved["optimizer"]))
            self._errors[int(node_id)] = np.asarray(d["errors"][node_id], dtype=np.float64).copy()
        self._raw_min = float(d["raw_min"])
        self._raw_max = float(d["raw_max"])
        self._t = int(d["t"])

    def _adapt_map(self, phi: np.ndarray) -> int:
        """itm.update, then drop the predictors (and histories) of the nodes it deleted."""
        n = self.itm.update(phi)
        for node_id in self.itm.removed_ids.tolist():
            self.predictors.pop(node_id, None)  # a node never matched has no predictor yet
            self._errors.pop(node_id, None)
        return n

    def _predictor(self, node_id: int) -> LocalPredictor:
        """The node's predictor, created on first use with a seed derived from (seed, node id)."""
        if node_id not in self.predictors:
            seed = int(np.random.SeedSequence([self.seed, node_id]).generate_state(1)[0])
            self.predictors[node_id] = LocalPredictor(
                self.phi_dim,
                self.action_dim,
                self.cfg.predictor_hidden,
                self.cfg.predictor_lr,
                seed,
            )
            self._errors[node_id] = np.zeros(0, dtype=np.float64)
        return self.predictors[node_id]

    def _normalise(self, raw: float) -> float:
        """Running min–max over every r_raw seen so far, this one included; 0 while max == min."""
        self._raw_min = min(self._raw_min, raw)
        self._raw_max = max(self._raw_max, raw)
        span = self._raw_max - self._raw_min
        return (raw - self._raw_min) / span if span > 0.0 else 0.0

    def _check_episode(
        self, phis: np.ndarray, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        phis, actions = np.asarray(phis), np.asarray(actions)
        steps = len(actions)
        if phis.shape != (steps + 1, self.phi_dim) or actions.shape != (steps, self.action_dim):
            raise ValueError(
                f"need phis [T+1, {self.phi_dim}] and actions [T, {self.action_dim}], "
                f"got {phis.shape} and {actions.shape}"
            )
        if not (np.all(np.isfinite(phis)) and np.all(np.isfinite(actions))):
            raise ValueError("phis and actions must be finite")
        return phis.astype(np.float32), actions.astype(np.float32)
