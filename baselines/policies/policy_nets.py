"""The networks of the learned fleet policies, and their file format (``policy.pt``).

* :class:`CentralMLP`: the env's flat observation (B, obs_dim) to the flat action
  (B, N * action_dim); tanh hidden layers, a linear head clipped to [-1, 1]. Its layers are
  laid out as the actor of stable-baselines3's ``MlpPolicy`` (``mlp_extractor.policy_net`` then
  ``action_net``), so BC weights start PPO and PPO's actor exports back (``from_sb3``).
* :class:`PerRobotNet`: one network shared by every robot (decentralised). A robot's
  observation (``Task.observe_agents``: its own 11 + R + 2 features, then one 5-slot per other
  robot) is split: the neighbour slots go through a shared encoder and are averaged over the
  neighbours present (mask 1), DeepSets style, so the same weights run for any fleet size.

A policy file is ``torch.save({"meta": meta, "state_dict": ...})``: ``meta`` names the ``net``
class and its sizes, the ``view`` (``central`` or ``per_robot``), the ``method`` and the
``command`` that trained it; :func:`load_policy_file` rebuilds the network (``weights_only``
loading: no pickled code runs).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torch import nn

from gcm_env.atomic import atomic_output

__all__ = ["NEIGHBOUR_SLOT", "CentralMLP", "PerRobotNet", "load_policy_file", "save_policy_file"]

#: Length of one neighbour slot of the per-robot observation: offset (3), A_ij, mask.
NEIGHBOUR_SLOT = 5


def _mlp(sizes: list[int]) -> nn.Sequential:
    """Linear + Tanh for each consecutive pair of ``sizes``."""
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:], strict=True):
        layers += [nn.Linear(a, b), nn.Tanh()]
    return nn.Sequential(*layers)


class CentralMLP(nn.Module):
    """Flat observation (B, obs_dim) -> action (B, act_dim) in [-1, 1]."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...] = (256, 256)) -> None:
        super().__init__()
        self.config = {"obs_dim": obs_dim, "act_dim": act_dim, "hidden": list(hidden)}
        self.body = _mlp([obs_dim, *hidden])
        self.head = nn.Linear(hidden[-1] if hidden else obs_dim, act_dim)

    def raw(self, x: torch.Tensor) -> torch.Tensor:
        """The unclipped output (the Gaussian mean of the PPO actor)."""
        return self.head(self.body(x))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.raw(x).clamp(-1.0, 1.0)

    def to_sb3(self, policy: Any) -> None:
        """Copy these weights into an SB3 ``ActorCriticPolicy`` with the same ``pi`` layers."""
        policy.mlp_extractor.policy_net.load_state_dict(self.body.state_dict())
        policy.action_net.load_state_dict(self.head.state_dict())

    @classmethod
    def from_sb3(cls, policy: Any, hidden: tuple[int, ...]) -> CentralMLP:
        """The deterministic actor of an SB3 ``ActorCriticPolicy`` (tanh ``pi`` layers)."""
        net = cls(policy.observation_space.shape[0], policy.action_space.shape[0], hidden)
        net.body.load_state_dict(policy.mlp_extractor.policy_net.state_dict())
        net.head.load_state_dict(policy.action_net.state_dict())
        return net


class PerRobotNet(nn.Module):
    """Per-robot observations (B, D) -> per-robot actions (B, act_dim), any neighbour count.

    Args:
        own_dim: length of the robot's own features (11 + R + 2).
        act_dim: action_dim of one robot.
        hidden: sizes of the decision layers.
        embed: size of the neighbour encoding.
    """

    def __init__(
        self, own_dim: int, act_dim: int, hidden: tuple[int, ...] = (128, 128), embed: int = 32
    ) -> None:
        super().__init__()
        self.config = {"own_dim": own_dim, "act_dim": act_dim, "hidden": list(hidden)}
        self.config["embed"] = embed
        self.own_dim = own_dim
        self.encoder = _mlp([NEIGHBOUR_SLOT, embed, embed])
        self.body = _mlp([own_dim + embed, *hidden])
        self.head = nn.Linear(hidden[-1], act_dim)

    def raw(self, x: torch.Tensor) -> torch.Tensor:
        """The unclipped output."""
        own = x[:, : self.own_dim]
        slots = x[:, self.own_dim :].reshape(x.shape[0], -1, NEIGHBOUR_SLOT)
        mask = slots[:, :, NEIGHBOUR_SLOT - 1 :]
        pooled = (self.encoder(slots) * mask).sum(1) / mask.sum(1).clamp(min=1.0)
        return self.head(self.body(torch.cat([own, pooled], dim=-1)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.raw(x).clamp(-1.0, 1.0)


_NETS = {"CentralMLP": CentralMLP, "PerRobotNet": PerRobotNet}


def save_policy_file(path: str | Path, net: nn.Module, meta: dict[str, Any]) -> None:
    """Write ``net`` and ``meta`` (``view``, ``method``, ``command``...) to ``path`` atomically."""
    doc = {
        "meta": {**meta, "net": type(net).__name__, "config": dict(net.config)},
        "state_dict": {k: v.detach().cpu() for k, v in net.state_dict().items()},
    }
    with atomic_output(path) as tmp:
        torch.save(doc, tmp)


def load_policy_file(path: str | Path) -> tuple[nn.Module, dict[str, Any]]:
    """The network (in eval mode) and the meta of a policy file; ``ValueError`` if malformed."""
    try:
        doc = torch.load(path, map_location="cpu", weights_only=True)
        meta = doc["meta"]
        cls = _NETS[meta["net"]]
        cfg = dict(meta["config"])
        cfg["hidden"] = tuple(cfg["hidden"])
        net = cls(**cfg)
        net.load_state_dict(doc["state_dict"])
    except (OSError, RuntimeError, KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{path}: not a policy file written by train/ ({e!r})") from None
    return net.eval(), meta
