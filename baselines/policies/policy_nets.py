"""The networks of the learned fleet policies, and their file format (``policy.pt``).

* :class:`CentralMLP`: the env's flat observation (B, obs_dim) to the flat action
  (B, N * action_dim); tanh hidden layers, a linear head clipped to [-1, 1]. Its layers are
  laid out as the actor of stable-baselines3's ``MlpPolicy`` (``mlp_extractor.policy_net`` then
  ``action_net``), so BC weights start PPO and PPO's actor exports back (``from_sb3``).
* :class:`PerRobotNet`: one network shared by every robot (decentralised). A robot's
  observation (``Task.observe_agents``: its own 11 + R + 2 features, then one 5-slot per other
  robot) is split: the neighbour slots go through a shared encoder and are averaged over the
  neighbours present (mask 1), DeepSets style, so the same weights run for any fleet size.
* :class:`~baselines.policies.graph_net.GraphPolicy` (view ``graph``): K rounds of message
  passing over the communication graph read from the same per-robot observations.

A policy file is ``torch.save({"meta": meta, "state_dict": ...})``: ``meta`` names the ``net``
class and its sizes, the ``view`` (``central`` or ``per_robot``), the ``method`` and the
``command`` that trained it; :func:`load_policy_file` rebuilds the network (``weights_only``
loading: no pickled code runs) once the file, its config and the parameter count that config
implies are checked (at most :data:`MAX_PARAMETERS`, computed before anything is allocated);
anything else is refused in one line, ``PATH: not a policy file (why)``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torch import nn

from baselines.policies.graph_net import GraphPolicy
from gcm_env.atomic import atomic_output
from gcm_env.task import NEIGHBOUR_SLOT  # offset (3), A_ij, mask: the task's layout

__all__ = [
    "NEIGHBOUR_SLOT",
    "CentralMLP",
    "PerRobotNet",
    "TanhMLP",
    "load_policy_file",
    "save_policy_file",
]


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


class TanhMLP(nn.Module):
    """One robot's observation (B, obs_dim) -> its action tanh(MLP(x)) (B, act_dim): the
    deterministic actor of BenchMARL's MLP with a TanhNormal head (MAPPO, IPPO), exported by
    ``train/marl.py`` (the head keeps only the ``loc`` rows)."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...] = (256, 256)) -> None:
        super().__init__()
        self.config = {"obs_dim": obs_dim, "act_dim": act_dim, "hidden": list(hidden)}
        self.body = _mlp([obs_dim, *hidden])
        self.head = nn.Linear(hidden[-1] if hidden else obs_dim, act_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.head(self.body(x)))


_NETS = {
    "CentralMLP": CentralMLP,
    "PerRobotNet": PerRobotNet,
    "GraphPolicy": GraphPolicy,
    "TanhMLP": TanhMLP,
}


def save_policy_file(path: str | Path, net: nn.Module, meta: dict[str, Any]) -> None:
    """Write ``net`` and ``meta`` (``view``, ``method``, ``command``...) to ``path`` atomically."""
    doc = {
        "meta": {**meta, "net": type(net).__name__, "config": dict(net.config)},
        "state_dict": {k: v.detach().cpu() for k, v in net.state_dict().items()},
    }
    with atomic_output(path) as tmp:
        torch.save(doc, tmp)


#: Bounds checked before anything is built: a policy file is small (the shipped ones hold at most
#: a few hundred thousand parameters), so a file or config beyond these is not one of ours.
MAX_POLICY_BYTES = 64 * 2**20
MAX_PARAMETERS = 10_000_000
_MAX_SIZE = 1_000_000  # one config number (a layer width, a dimension, a round count)
_MAX_LIST = 16  # entries of a config list (hidden layers)


def _linear(a: int, b: int) -> int:
    return a * b + b


def _mlp_count(sizes: list[int]) -> int:
    return sum(_linear(a, b) for a, b in zip(sizes[:-1], sizes[1:], strict=False))


def _count_central(obs_dim, act_dim, hidden=(256, 256)) -> int:
    return _mlp_count([obs_dim, *hidden]) + _linear(hidden[-1] if hidden else obs_dim, act_dim)


def _count_per_robot(own_dim, act_dim, hidden=(128, 128), embed=32) -> int:
    if not hidden:
        raise ValueError("hidden is empty")
    encoder = _mlp_count([NEIGHBOUR_SLOT, embed, embed])
    return encoder + _mlp_count([own_dim + embed, *hidden]) + _linear(hidden[-1], act_dim)


def _count_graph(own_dim, act_dim, hidden=(128,), rounds=2) -> int:
    if len(hidden) != 1:
        raise ValueError("hidden must be (width,)")
    h = hidden[0]
    message = _mlp_count([2 * h + NEIGHBOUR_SLOT - 1, h, h])
    update = _mlp_count([2 * h + 1, h, h])
    return _mlp_count([own_dim, h, h]) + rounds * (message + update) + _mlp_count([h, h, act_dim])


#: The parameter count of each net from its config, without building it (tested against the
#: built nets): a config asking for 40000-wide layers is refused before any allocation.
_PARAMETER_COUNTS = {
    "CentralMLP": _count_central,
    "PerRobotNet": _count_per_robot,
    "GraphPolicy": _count_graph,
    "TanhMLP": _count_central,
}


class _NotAPolicy(Exception):
    """Why a file is not a policy file (one line)."""


def _size(value: Any, key: str) -> int:
    if type(value) is not int or not 1 <= value <= _MAX_SIZE:  # bool, float, str... refused
        raise _NotAPolicy(f"config {key} must be a whole number in [1, {_MAX_SIZE}], got "
                          f"{_short(value)}")  # fmt: skip
    return value


def _short(value: Any) -> str:
    import reprlib

    return (
        reprlib.repr(value)
        if isinstance(value, int | float | str | list | tuple | dict)
        else (type(value).__name__)
    )


def _check_config(name: str, config: Any) -> dict[str, Any]:
    """The constructor arguments of ``name`` from ``config``, checked and bounded."""
    if not isinstance(config, dict) or not all(isinstance(k, str) for k in config):
        raise _NotAPolicy("meta config is not a mapping of names")
    cfg: dict[str, Any] = {}
    for key, value in config.items():
        if isinstance(value, list | tuple):
            if len(value) > _MAX_LIST:
                raise _NotAPolicy(f"config {key} has {len(value)} entries (at most {_MAX_LIST})")
            cfg[key] = tuple(_size(v, key) for v in value)
        else:
            cfg[key] = _size(value, key)
    try:
        count = _PARAMETER_COUNTS[name](**cfg)
    except (TypeError, ValueError) as e:
        raise _NotAPolicy(f"config does not fit {name}: {str(e).splitlines()[0]}") from None
    if count > MAX_PARAMETERS:
        raise _NotAPolicy(f"config asks for {count:,} parameters (at most {MAX_PARAMETERS:,})")
    return cfg


def _read_archive(path: Path) -> Any:
    """``torch.load`` of a bounded regular file that is a torch zip archive, weights only."""
    import stat
    import zipfile

    st = path.stat()
    if not stat.S_ISREG(st.st_mode):
        raise _NotAPolicy("not a regular file")
    if st.st_size == 0:
        raise _NotAPolicy("empty file")
    if st.st_size > MAX_POLICY_BYTES:
        raise _NotAPolicy(f"{st.st_size:,} bytes (at most {MAX_POLICY_BYTES:,})")
    try:
        with zipfile.ZipFile(path) as z:
            entries = z.infolist()
    except (zipfile.BadZipFile, OSError, ValueError, EOFError):
        raise _NotAPolicy("not a zip archive, as torch files are") from None
    if not any(e.filename.endswith("/data.pkl") for e in entries):
        raise _NotAPolicy("a zip archive without data.pkl: not a torch file")
    if sum(e.file_size for e in entries) > MAX_POLICY_BYTES:
        raise _NotAPolicy(f"its archive unpacks to more than {MAX_POLICY_BYTES:,} bytes")
    try:  # weights only: a pickle that would import or call anything is refused, never run
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - torch raises many kinds; their text is not ours
        raise _NotAPolicy(
            f"a torch archive that does not read as plain weights ({type(e).__name__})"
        ) from None


def _check_weights(net: nn.Module, state: Any) -> None:
    if not isinstance(state, dict) or not all(
        isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in state.items()
    ):
        raise _NotAPolicy("state_dict is not a mapping of names to tensors")
    want = {k: tuple(v.shape) for k, v in net.state_dict().items()}
    got = {k: tuple(v.shape) for k, v in state.items()}
    if want != got:
        wrong = sorted(set(want) ^ set(got)) or sorted(k for k in want if want[k] != got[k])
        raise _NotAPolicy(f"its weights do not fit {type(net).__name__}{net.config}: {wrong[0]}")
    for k, v in state.items():
        if not v.is_floating_point() or not bool(torch.isfinite(v).all()):
            raise _NotAPolicy(f"weight {k} is not finite floating point")


def load_policy_file(path: str | Path) -> tuple[nn.Module, dict[str, Any]]:
    """The network (in eval mode) and the meta of a policy file.

    Raises:
        ValueError: one line, ``PATH: not a policy file (why)``, for anything but a file written
            by :func:`save_policy_file`: empty, random bytes, a pickle (never unpickled beyond
            plain weights: no code in it runs), a zip that is not a torch archive, a config of
            the wrong types or asking for more than :data:`MAX_PARAMETERS` parameters (refused
            before any allocation), weights that do not fit the config.
    """
    try:
        doc = _read_archive(Path(path))
        if not isinstance(doc, dict) or not isinstance(doc.get("meta"), dict):
            raise _NotAPolicy("no meta mapping")
        meta = doc["meta"]
        name = meta.get("net")
        if not isinstance(name, str) or name not in _NETS:
            raise _NotAPolicy(f"meta net {_short(name)} is not one of {', '.join(_NETS)}")
        cfg = _check_config(name, meta.get("config"))
        try:
            net = _NETS[name](**cfg)
        except (TypeError, ValueError, IndexError) as e:
            raise _NotAPolicy(f"config does not fit {name}: {str(e).splitlines()[0]}") from None
        _check_weights(net, doc.get("state_dict"))
        net.load_state_dict(doc["state_dict"])
    except _NotAPolicy as e:
        raise ValueError(f"{path}: not a policy file ({e})") from None
    except OSError as e:
        raise ValueError(f"{path}: cannot read the policy file ({e.strerror or e})") from None
    return net.eval(), meta
