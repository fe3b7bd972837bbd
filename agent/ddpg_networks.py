"""DDPG from pixels (Lillicrap et al. 2016, Sec. 7): separate conv towers for actor and critic.

Each tower: convs (ddpg.conv_filters, ddpg.conv_kernel, stride 1, valid padding, ReLU) → flatten →
FC(fc_hidden, ReLU) → FC(fc_hidden, ReLU). The critic receives the action at its 2nd FC layer.
Final layers are initialised uniform in ±final_init. Inputs are float NCHW in [0, 1].
"""

from __future__ import annotations

import torch
from torch import nn

from icac.agent.config import DDPGConfig


def uniform_linear(in_features: int, out_features: int, bound: float) -> nn.Linear:
    """Linear layer, weights and biases uniform in ±bound (Lillicrap et al.: 3e-4 for pixels)."""
    layer = nn.Linear(in_features, out_features)
    nn.init.uniform_(layer.weight, -bound, bound)
    nn.init.uniform_(layer.bias, -bound, bound)
    return layer


class ConvTower(nn.Module):
    """Valid-padded ReLU convs → flatten; `out_features` is the flattened size."""

    def __init__(self, ddpg: DDPGConfig, obs_shape: tuple[int, int, int]) -> None:
        super().__init__()
        h, w, in_ch = obs_shape
        layers: list[nn.Module] = []
        for out_ch in ddpg.conv_filters:
            layers += [nn.Conv2d(in_ch, out_ch, ddpg.conv_kernel), nn.ReLU()]
            in_ch = out_ch
            h, w = h - ddpg.conv_kernel + 1, w - ddpg.conv_kernel + 1
        if h < 1 or w < 1:
            raise ValueError(f"image {obs_shape[:2]} too small for {len(ddpg.conv_filters)} convs")
        self.convs = nn.Sequential(*layers)
        self.out_features = h * w * in_ch

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Float NCHW → [N, out_features]."""
        return self.convs(x).flatten(1)


class DDPGActor(nn.Module):
    """μ(s | θμ): tower → FC → FC → |A| tanh."""

    def __init__(self, ddpg: DDPGConfig, obs_shape: tuple[int, int, int], action_dim: int) -> None:
        super().__init__()
        self.tower = ConvTower(ddpg, obs_shape)
        self.fc1 = nn.Linear(self.tower.out_features, ddpg.fc_hidden)
        self.fc2 = nn.Linear(ddpg.fc_hidden, ddpg.fc_hidden)
        self.out = uniform_linear(ddpg.fc_hidden, action_dim, ddpg.final_init)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Float NCHW → actions [N, |A|] in [−1, 1]."""
        h = torch.relu(self.fc2(torch.relu(self.fc1(self.tower(x)))))
        return torch.tanh(self.out(h))


class DDPGCritic(nn.Module):
    """Q(s, a | θQ): tower → FC → [FC ⊕ a] → FC → 1 linear; the action enters at the 2nd FC."""

    def __init__(self, ddpg: DDPGConfig, obs_shape: tuple[int, int, int], action_dim: int) -> None:
        super().__init__()
        self.tower = ConvTower(ddpg, obs_shape)
        self.fc1 = nn.Linear(self.tower.out_features, ddpg.fc_hidden)
        self.fc2 = nn.Linear(ddpg.fc_hidden + action_dim, ddpg.fc_hidden)
        self.out = uniform_linear(ddpg.fc_hidden, 1, ddpg.final_init)

    def forward(self, x: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Float NCHW, actions [N, |A|] → Q [N]."""
        h = torch.relu(self.fc1(self.tower(x)))
        h = torch.relu(self.fc2(torch.cat([h, action], dim=1)))
        return self.out(h).squeeze(-1)
