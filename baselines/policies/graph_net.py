"""A graph policy: message passing over the fleet's communication graph, one set of weights for
any fleet size.

Input: the per-robot observations (``Task.observe_agents``), (N, D) for one fleet or (B, N, D)
for B fleets of the same size. Robot i's row holds its own features (the first ``own_dim``),
then one neighbour slot per other robot j in index order: ``(p_j - p_i) / D`` (3), ``A_ij``,
and a mask that is 1 when j is within the neighbour range D. The graph is read from those
slots: an edge j -> i exists where the mask is 1 (what robot i senses of j), and its features
are the offset and ``A_ij``. So the policy needs nothing beyond what ``observe_agents`` gives,
and ``gcm evaluate`` drives it like the per-robot network.

Network (after Tolstaya et al., CoRL 2019, and Gama et al., 2021: graph networks trained by
imitation of a centralised expert, transferred to larger teams):

* an encoder of each robot's own features, ``h_i = enc(own_i)``;
* ``rounds`` (K >= 2) rounds of message passing, each with its own weights:
  ``m_ij = msg(h_i, h_j, offset_ij, A_ij)`` for every edge, averaged over i's neighbours, and
  the update ``h_i <- h_i + upd(h_i, mean_j m_ij, deg_i / 8)`` (residual); after K rounds a
  robot's state depends on robots up to K hops away;
* a per-robot head to the action, clipped to [-1, 1].

Plain torch rather than torch-geometric: the graphs have at most a few tens of nodes and are
dense within range, so gathering the (N, N - 1) neighbour pairs as one tensor is simpler and
faster on a CPU than sparse scatter over edge lists, and it adds no dependency.
"""

from __future__ import annotations

import torch
from torch import nn

from gcm_env.task import NEIGHBOUR_SLOT

__all__ = ["SLOT", "GraphPolicy"]

#: Length of one neighbour slot (offset 3, A_ij, mask): the task's ``NEIGHBOUR_SLOT``.
SLOT = NEIGHBOUR_SLOT
#: Degrees are divided by this so the update's input stays near [0, 1] for the fleets trained on.
_DEGREE_SCALE = 8.0


def _mlp(sizes: list[int], last_act: bool = True) -> nn.Sequential:
    layers: list[nn.Module] = []
    for k, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        layers.append(nn.Linear(a, b))
        if last_act or k < len(sizes) - 2:
            layers.append(nn.Tanh())
    return nn.Sequential(*layers)


class GraphPolicy(nn.Module):
    """Per-robot observations (N, D) or (B, N, D) -> actions (N, A) or (B, N, A), any N >= 1.

    Args:
        own_dim: length of a robot's own features (``agent_obs_dim - 5 (N - 1)``).
        act_dim: action_dim of one robot.
        hidden: ``(width,)``: the width of the node states and of every layer (a tuple like the
            other nets' ``hidden``, so one policy-file loader serves them all).
        rounds: message-passing rounds (hops), at least 1.
    """

    def __init__(
        self, own_dim: int, act_dim: int, hidden: tuple[int, ...] = (128,), rounds: int = 2
    ) -> None:
        super().__init__()
        widths = (hidden,) if isinstance(hidden, int) else tuple(hidden)
        if len(widths) != 1 or widths[0] < 1 or rounds < 1:
            raise ValueError(
                f"GraphPolicy needs hidden=(width,) and rounds >= 1, got {hidden}, {rounds}"
            )
        hidden = int(widths[0])
        self.config = {"own_dim": own_dim, "act_dim": act_dim, "hidden": [hidden]}
        self.config["rounds"] = rounds
        self.own_dim = own_dim
        self.encoder = _mlp([own_dim, hidden, hidden])
        self.messages = nn.ModuleList(
            _mlp([2 * hidden + SLOT - 1, hidden, hidden]) for _ in range(rounds)
        )
        self.updates = nn.ModuleList(
            _mlp([2 * hidden + 1, hidden, hidden], last_act=False) for _ in range(rounds)
        )
        self.head = nn.Sequential(nn.Linear(hidden, hidden), nn.Tanh(), nn.Linear(hidden, act_dim))

    def raw(self, x: torch.Tensor) -> torch.Tensor:
        """The unclipped output, same leading shape as ``x``."""
        single = x.dim() == 2
        if single:
            x = x[None]
        b, n, d = x.shape
        if d != self.own_dim + SLOT * (n - 1):
            raise ValueError(
                f"GraphPolicy: rows of {d} features do not fit {n} robots with {self.own_dim} "
                f"own features and {SLOT} per neighbour"
            )
        h = self.encoder(x[..., : self.own_dim])
        if n > 1:
            slots = x[..., self.own_dim :].reshape(b, n, n - 1, SLOT)
            edge = slots[..., : SLOT - 1]  # offset (3), A_ij
            mask = slots[..., SLOT - 1 :]
            degree = mask.sum(2)  # (b, n, 1)
            # slot k of robot i is robot k (k < i) or k + 1 (k >= i)
            k = torch.arange(n - 1)
            i = torch.arange(n)[:, None]
            other = k[None, :] + (k[None, :] >= i).long()  # (n, n - 1)
            width = h.shape[-1]
            for msg, upd in zip(self.messages, self.updates, strict=True):
                # msg's first layer on cat(h_i, h_j, e_ij), split by input so the node parts
                # are computed once per robot, not once per edge
                first = msg[0]
                w_i, w_j, w_e = first.weight.split([width, width, SLOT - 1], dim=1)
                pre = (h @ w_i.T)[:, :, None] + (h @ w_j.T)[:, other] + edge @ w_e.T + first.bias
                m = msg[2:](torch.tanh(pre)) * mask
                pooled = m.sum(2) / degree.clamp(min=1.0)
                h = h + upd(torch.cat([h, pooled, degree / _DEGREE_SCALE], dim=-1))
        else:  # a lone robot: no messages, the same updates on an empty neighbourhood
            zero = torch.zeros_like(h)
            for upd in self.updates:
                h = h + upd(torch.cat([h, zero, zero[..., :1]], dim=-1))
        out = self.head(h)
        return out[0] if single else out

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.raw(x).clamp(-1.0, 1.0)
