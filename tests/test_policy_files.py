"""Policy files (``policy.pt``): a file that is not one of ours is refused on one line that names
it and says "not a policy file"; no pickled code runs; no config allocates before it is bounded."""

from __future__ import annotations

import io
import os
import pickle
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from baselines.policies import policy_nets
from baselines.policies.graph_net import GraphPolicy
from baselines.policies.policy_nets import (
    MAX_PARAMETERS,
    CentralMLP,
    PerRobotNet,
    load_policy_file,
    save_policy_file,
)

HOSTILE = Path(__file__).resolve().parent / "hostile"
META = {"view": "central", "method": "bc", "command": "test"}


def refusal(path: Path) -> str:
    """The one-line error for ``path``; checks its form."""
    with pytest.raises(ValueError) as info:
        load_policy_file(path)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(f"{path}: not a policy file ("), msg
    assert "weights_only" not in msg and "Traceback" not in msg
    return msg


def saved(tmp_path: Path, doc: object, name: str = "policy.pt") -> Path:
    path = tmp_path / name
    torch.save(doc, path)
    return path


def good_doc(net: torch.nn.Module = None) -> dict:
    net = net if net is not None else CentralMLP(6, 4, (8, 8))
    return {
        "meta": {**META, "net": type(net).__name__, "config": dict(net.config)},
        "state_dict": {k: v.clone() for k, v in net.state_dict().items()},
    }


@pytest.mark.parametrize(
    "net",
    [
        CentralMLP(6, 4, (8, 8)),
        CentralMLP(6, 4, ()),
        PerRobotNet(7, 2, (8,), 4),
        GraphPolicy(7, 2, (8,), 3),
    ],
    ids=["central", "central-linear", "per-robot", "graph"],
)
def test_a_saved_policy_loads_back(tmp_path, net):
    save_policy_file(tmp_path / "policy.pt", net, META)
    back, meta = load_policy_file(tmp_path / "policy.pt")
    assert type(back) is type(net) and meta["config"] == net.config and not back.training
    for (k, a), (_, b) in zip(net.state_dict().items(), back.state_dict().items(), strict=True):
        assert torch.equal(a, b), k


@pytest.mark.parametrize(
    "name, config",
    [
        ("CentralMLP", {"obs_dim": 129, "act_dim": 16, "hidden": [256, 256]}),
        ("CentralMLP", {"obs_dim": 5, "act_dim": 3, "hidden": []}),
        ("PerRobotNet", {"own_dim": 27, "act_dim": 4, "hidden": [128, 128], "embed": 32}),
        ("PerRobotNet", {"own_dim": 3, "act_dim": 1, "hidden": [5]}),
        ("GraphPolicy", {"own_dim": 27, "act_dim": 4, "hidden": [64], "rounds": 3}),
        ("GraphPolicy", {"own_dim": 9, "act_dim": 2, "hidden": [7]}),
    ],
)
def test_the_size_bound_counts_exactly_what_the_net_builds(name, config):
    cfg = policy_nets._check_config(name, config)
    built = policy_nets._NETS[name](**cfg)
    assert policy_nets._PARAMETER_COUNTS[name](**cfg) == sum(p.numel() for p in built.parameters())


@pytest.mark.parametrize(
    "name", ["policy_empty.pt", "policy_random.pt", "policy_plain.zip.pt", "policy_huge_config.pt"]
)
def test_committed_hostile_policy_files_are_refused(name, monkeypatch):
    def no_layers(*args, **kwargs):
        raise AssertionError("a layer was built before the file was accepted")

    monkeypatch.setattr(torch.nn.Linear, "__init__", no_layers)
    msg = refusal(HOSTILE / name)
    if name == "policy_huge_config.pt":  # 40000-wide layers: 3.2 billion parameters, refused
        assert f"at most {MAX_PARAMETERS:,}" in msg


class _RunsCode:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_a_malicious_pickle_runs_no_code(tmp_path):
    marker = tmp_path / "pwned"
    raw = tmp_path / "raw.pt"  # the legacy (non-zip) torch format is a bare pickle
    raw.write_bytes(pickle.dumps({"meta": _RunsCode(marker)}))
    refusal(raw)
    in_zip = saved(tmp_path, {"meta": _RunsCode(marker), "state_dict": {}}, "zip.pt")
    assert "as plain weights" in refusal(in_zip)
    assert not marker.exists()


def _config(**changes) -> dict:
    doc = good_doc()
    doc["meta"]["config"].update(changes)
    return doc


@pytest.mark.parametrize(
    "doc, says",
    [
        ([1, 2, 3], "no meta"),
        ({"meta": "central", "state_dict": {}}, "no meta"),
        ({"meta": {"net": "os.system", "config": {}}}, "is not one of"),
        ({"meta": {"net": ["CentralMLP"], "config": {}}}, "is not one of"),
        ({"meta": {"net": "CentralMLP", "config": [6, 4]}}, "not a mapping"),
        (_config(hidden="256"), "config hidden"),
        (_config(hidden=[8.0, 8]), "config hidden"),
        (_config(obs_dim=True), "config obs_dim"),
        (_config(obs_dim=-1), "config obs_dim"),
        (_config(obs_dim=10**30), "config obs_dim"),
        (_config(hidden=[8] * 1000), "entries"),
        (_config(hidden=[100_000, 100_000]), "parameters"),
        (_config(bogus=3), "does not fit CentralMLP"),
        (
            {
                "meta": {
                    "net": "PerRobotNet",
                    "config": {"own_dim": 3, "act_dim": 1, "hidden": []},
                },
                "state_dict": {},
            },
            "does not fit PerRobotNet",
        ),  # fmt: skip
        (
            {
                "meta": {
                    "net": "GraphPolicy",
                    "config": {"own_dim": 3, "act_dim": 1, "hidden": [4], "rounds": 10**6},
                }
            },
            "parameters",
        ),  # fmt: skip
        (_config(obs_dim=7), "do not fit"),  # weights of a 6-input net
        # a 1.6-billion-element view of one stored float (stride 0): refused by its shape
        (
            {
                **good_doc(),
                "state_dict": {
                    **good_doc()["state_dict"],
                    "head.weight": torch.zeros(1).expand(40000, 40000),
                },
            },
            "do not fit",
        ),  # fmt: skip
        ({**good_doc(), "state_dict": [1, 2]}, "state_dict"),
        ({**good_doc(), "state_dict": {"body.0.weight": "text"}}, "state_dict"),
    ],
)
def test_malformed_contents_are_refused_on_one_line(tmp_path, doc, says):
    assert says in refusal(saved(tmp_path, doc))


def test_weights_that_are_not_finite_floats_are_refused(tmp_path):
    doc = good_doc()
    doc["state_dict"]["head.bias"] = torch.full_like(doc["state_dict"]["head.bias"], np.nan)
    assert "head.bias" in refusal(saved(tmp_path, doc, "nan.pt"))
    doc = good_doc()
    doc["state_dict"]["head.bias"] = doc["state_dict"]["head.bias"].to(torch.int64)
    assert "head.bias" in refusal(saved(tmp_path, doc, "int.pt"))


def test_files_that_are_not_plain_or_are_too_big_are_refused(tmp_path):
    (tmp_path / "dir.pt").mkdir()
    assert "not a regular file" in refusal(tmp_path / "dir.pt")
    fifo = tmp_path / "fifo.pt"
    os.mkfifo(fifo)
    assert "not a regular file" in refusal(fifo)  # not opened: no hang
    big = tmp_path / "big.pt"
    with open(big, "wb") as f:  # sparse: no disk used
        f.truncate(policy_nets.MAX_POLICY_BYTES + 1)
    assert "bytes (at most" in refusal(big)
    buf = io.BytesIO()  # a small zip that claims to unpack to more than the bound
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("policy/data.pkl", b"\0" * (policy_nets.MAX_POLICY_BYTES + 1))
    (tmp_path / "bomb.pt").write_bytes(buf.getvalue())
    assert "unpacks to more than" in refusal(tmp_path / "bomb.pt")


def test_gcm_evaluate_refuses_a_bad_policy_file_with_exit_2(tmp_path, capsys):
    from baselines.cli import main

    for name in ("policy_random.pt", "policy_huge_config.pt"):
        code = main(["evaluate", str(HOSTILE / name), "--env", "gcm_env/Open-v0", "--seeds", "0"])
        err = capsys.readouterr().err
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
        assert f"{HOSTILE / name}: not a policy file" in lines[0]
    folder = tmp_path / "model"
    folder.mkdir()
    (folder / "policy.pt").write_bytes(b"")
    assert main(["evaluate", str(folder), "--env", "gcm_env/Open-v0", "--seeds", "0"]) == 2
    assert "policy.pt: not a policy file (empty file)" in capsys.readouterr().err
