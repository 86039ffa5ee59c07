"""The core imports cleanly: no Gymnasium or PettingZoo for the model, ids still registered."""

from __future__ import annotations

import importlib
import importlib.util
import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from gcm_env.envs.after_import import _FINDER, call_after_import

ROOT = Path(__file__).resolve().parent.parent


def _fresh_python(code: str) -> str:
    r = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
        env=dict(os.environ, PYTHONPATH=str(ROOT)),
    )
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


def test_core_imports_load_neither_gymnasium_nor_pettingzoo():
    out = _fresh_python(
        "import sys, gcm_env.scenario, gcm_env.geometry, gcm_env.connectivity, gcm_env.cli\n"
        "print(','.join(m for m in ('gymnasium', 'pettingzoo') if m in sys.modules))"
    )
    assert out == ""


@pytest.mark.parametrize(
    "imports", ["import gcm_env\nimport gymnasium", "import gymnasium\nimport gcm_env"]
)
def test_import_gcm_env_registers_the_ids_in_either_order(imports):
    out = _fresh_python(
        f"import sys\n{imports}\n"
        "spec = gymnasium.spec('gcm_env/Academic-v1')\n"
        "vector = spec.vector_entry_point is not None\n"
        "print(spec.max_episode_steps, vector, 'pettingzoo' in sys.modules)\n"
        "import pettingzoo\n"
        "print(type(pettingzoo.make('parallel', 'gcm_env/Open-v1')).__name__)"
    )
    assert out.splitlines() == ["1000 True False", "GCMParallelEnv"]


def test_the_parallel_env_alone_loads_pettingzoo_and_registers_it():
    out = _fresh_python(
        "import sys, gcm_env\n"
        "print('pettingzoo' in sys.modules)\n"
        "par = gcm_env.parallel_env(scenario='open')\n"
        "import pettingzoo\n"
        "print('gcm_env/Academic-v0' in pettingzoo.parallel_registry)"
    )
    assert out.splitlines() == ["False", "True"]


def _module(tmp_path: Path, name: str, body: str) -> None:
    (tmp_path / f"{name}.py").write_text(body)
    importlib.invalidate_caches()


def test_call_after_import_runs_after_the_module_body(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    name = "gcm_after_import_probe"
    _module(tmp_path, name, "VALUE = 7\n")
    seen = []
    call_after_import(name, lambda: seen.append(sys.modules[name].VALUE))
    assert seen == [] and _FINDER in sys.meta_path
    mod = importlib.import_module(name)
    assert seen == [7]
    assert name not in _FINDER.pending  # done once (the finder leaves when nothing is)
    assert type(mod.__loader__).__name__ == "SourceFileLoader"  # its own loader, not ours
    assert mod.__spec__.loader is mod.__loader__
    call_after_import(name, lambda: seen.append("now"))  # already imported: at once
    assert seen == [7, "now"]
    del sys.modules[name]


def test_a_failing_action_warns_and_the_import_still_succeeds(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    name = "gcm_after_import_failing"
    _module(tmp_path, name, "VALUE = 1\n")

    def register():
        raise RuntimeError("registry is closed")

    call_after_import(name, register)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mod = importlib.import_module(name)
    assert mod.VALUE == 1
    assert any("registry is closed" in str(w.message) for w in caught)
    del sys.modules[name]


def test_an_availability_check_does_not_use_up_the_action(tmp_path, monkeypatch):
    # importlib.util.find_spec("pettingzoo") is how RL libraries test for it, before importing
    monkeypatch.syspath_prepend(str(tmp_path))
    name = "gcm_after_import_looked_up"
    _module(tmp_path, name, "VALUE = 3\n")
    seen = []
    call_after_import(name, lambda: seen.append(sys.modules[name].VALUE))
    assert importlib.util.find_spec(name) is not None and seen == []
    importlib.import_module(name)
    assert seen == [3]
    del sys.modules[name]


def test_an_import_that_fails_keeps_the_action_for_the_next_one(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    name = "gcm_after_import_broken"
    _module(tmp_path, name, "raise ImportError('not yet')\n")
    seen = []
    call_after_import(name, lambda: seen.append("registered"))
    with pytest.raises(ImportError, match="not yet"):
        importlib.import_module(name)
    assert seen == [] and name in _FINDER.pending
    _module(tmp_path, name, "VALUE = 4\n")  # another size: the cached bytecode is stale
    importlib.import_module(name)
    assert seen == ["registered"]
    del sys.modules[name]
