"""The saved policy networks evaluated in numpy, for acting one step at a time.

A policy acts on one fleet per step: a few small matrix products. Torch spends about 1 ms per
step of the graph policy on dispatch (each of its ~40 operators costs tens of microseconds on
a CPU, whatever the tensor size), while numpy does the same arithmetic in about a tenth of
that. :func:`numpy_forward` turns a network of :mod:`baselines.policies.policy_nets` into a
function ``f(x) -> net(x)`` with the same inputs and outputs as arrays (float32, the weights'
dtype). It computes what the torch ``forward`` computes, operation for operation; the results
agree to float32 rounding (the summation order of a matrix product may differ between the two
libraries), which the tests check for every network class and fleet size.

Training still runs in torch; this is only the acting path of ``gcm evaluate`` and the shield.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from torch import nn

__all__ = ["numpy_forward"]

Forward = Callable[[np.ndarray], np.ndarray]


def _layers(seq: nn.Module) -> list[tuple[np.ndarray, np.ndarray, bool]]:
    """``(W.T, b, tanh after)`` for each Linear of a Linear/Tanh sequence (or of one Linear)."""
    out: list[tuple[np.ndarray, np.ndarray, bool]] = []
    for module in [seq] if isinstance(seq, nn.Linear) else seq:
        if isinstance(module, nn.Linear):
            w = module.weight.detach().numpy().astype(np.float32)
            out.append((np.ascontiguousarray(w.T), module.bias.detach().numpy().copy(), False))
        elif isinstance(module, nn.Tanh) and out:
            out[-1] = (out[-1][0], out[-1][1], True)
        else:
            raise TypeError(f"numpy_forward: unsupported layer {module!r}")
    return out


def _run(layers: list[tuple[np.ndarray, np.ndarray, bool]], x: np.ndarray) -> np.ndarray:
    for w, b, act in layers:
        x = x @ w
        x += b
        if act:
            np.tanh(x, out=x)
    return x


def _mlp_forward(body: nn.Sequential, head: nn.Module, final: str) -> Forward:
    layers = _layers(body) + _layers(head)

    def forward(x: np.ndarray) -> np.ndarray:
        y = _run(layers, np.asarray(x, dtype=np.float32))
        return np.tanh(y) if final == "tanh" else np.clip(y, -1.0, 1.0)

    return forward


def _per_robot_forward(net: nn.Module) -> Forward:
    from baselines.policies.policy_nets import NEIGHBOUR_SLOT

    encoder, body = _layers(net.encoder), _layers(net.body) + _layers(net.head)
    own_dim = net.own_dim

    def forward(x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float32)
        slots = x[:, own_dim:].reshape(x.shape[0], -1, NEIGHBOUR_SLOT)
        mask = slots[:, :, NEIGHBOUR_SLOT - 1 :]
        pooled = (_run(encoder, slots) * mask).sum(1) / np.maximum(mask.sum(1), 1.0)
        return np.clip(_run(body, np.concatenate([x[:, :own_dim], pooled], -1)), -1.0, 1.0)

    return forward


def _graph_forward(net: nn.Module) -> Forward:
    from baselines.policies.graph_net import _DEGREE_SCALE, SLOT

    own_dim = net.own_dim
    encoder, head = _layers(net.encoder), _layers(net.head)
    rounds = []
    for msg, upd in zip(net.messages, net.updates, strict=True):
        first, *rest = _layers(msg)
        w, b, _ = first  # (2 width + SLOT - 1, width): rows for h_i, h_j, e_ij
        width = w.shape[1]
        parts = (w[:width], w[width : 2 * width], w[2 * width :])
        rounds.append((tuple(np.ascontiguousarray(p) for p in parts), b, rest, _layers(upd)))
    others: dict[int, np.ndarray] = {}

    def other_index(n: int) -> np.ndarray:
        # slot k of robot i is robot k (k < i) or k + 1 (k >= i), as in GraphPolicy.raw
        if n not in others:
            k = np.arange(n - 1)
            others[n] = k[None, :] + (k[None, :] >= np.arange(n)[:, None])
        return others[n]

    def forward(x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float32)
        single = x.ndim == 2
        if single:
            x = x[None]
        b, n, d = x.shape
        if d != own_dim + SLOT * (n - 1):
            raise ValueError(
                f"GraphPolicy: rows of {d} features do not fit {n} robots with {own_dim} "
                f"own features and {SLOT} per neighbour"
            )
        h = _run(encoder, x[..., :own_dim])
        if n > 1:
            slots = x[..., own_dim:].reshape(b, n, n - 1, SLOT)
            edge, mask = slots[..., : SLOT - 1], slots[..., SLOT - 1 :]
            degree = mask.sum(2)
            scaled = (degree / _DEGREE_SCALE).astype(np.float32)
            count = np.maximum(degree, 1.0)
            other = other_index(n)
            for (w_i, w_j, w_e), bias, rest, upd in rounds:
                # in place where the sums keep torch's order: ((h_i + h_j) + e_ij) + b, with
                # the first sum swapped (addition commutes exactly, it does not associate)
                pre = (h @ w_j)[:, other]
                pre += (h @ w_i)[:, :, None]
                pre += edge @ w_e
                pre += bias
                m = _run(rest, np.tanh(pre, out=pre))
                m *= mask
                pooled = m.sum(2)
                pooled /= count
                step = _run(upd, np.concatenate([h, pooled, scaled], -1))
                step += h
                h = step
        else:  # a lone robot: the same updates on an empty neighbourhood
            zero = np.zeros_like(h)
            for *_, upd in rounds:
                h = h + _run(upd, np.concatenate([h, zero, zero[..., :1]], -1))
        out = np.clip(_run(head, h), -1.0, 1.0)
        return out[0] if single else out

    return forward


def numpy_forward(net: nn.Module) -> Forward:
    """``net``'s ``forward`` as a numpy function (a copy of the weights as they are now)."""
    kind = type(net).__name__
    if kind == "GraphPolicy":
        return _graph_forward(net)
    if kind == "PerRobotNet":
        return _per_robot_forward(net)
    if kind == "CentralMLP":
        return _mlp_forward(net.body, net.head, "clip")
    if kind == "TanhMLP":
        return _mlp_forward(net.body, net.head, "tanh")
    raise TypeError(f"numpy_forward: no numpy version of {kind}")
