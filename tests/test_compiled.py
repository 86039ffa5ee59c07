"""The simplifier's compiled inner loops (baselines/planning/compiled.py) against the Python.

NEB and the shortcutter make their moves in compiled calls where the model allows it; the path,
every statistic and the checker's evaluation count must be those of the Python moves
(``compiled=False``), bit for bit. Budgets are sweeps and attempts, never seconds.
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from baselines.planning import compiled
from baselines.planning.cost import GCMObjective
from baselines.planning.neb import NEBParams, NEBResult, NEBSmoother
from baselines.planning.pipeline import build_problem, plan_once
from baselines.planning.shortcut import ShortcutParams, Shortcutter
from gcm_env.generate import generate_forest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(
    scope="module", params=["academic", "planar_academic", "warehouse", "forest-2", "forest-12"]
)
def planned(request):
    """A scenario's problem and a raw T-RRT path of it (budget: iterations); ``forest-N``: a
    generated forest with N robots (the compiled eigen-solver's smallest and largest fleet)."""
    name = request.param
    if name.startswith("forest-"):
        name = generate_forest(3, n_robots=int(name.split("-")[1]))
    problem = build_problem(name)
    path, _ = plan_once(problem, 0, time_limit=None, max_iterations=200_000)
    assert path is not None
    return problem, path


def _same_neb(a: NEBResult, b: NEBResult) -> None:
    for f in fields(NEBResult):
        if f.name == "time_s":
            continue
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert np.array_equal(x, y), f.name
        else:
            assert x == y, f.name


@pytest.mark.parametrize("params", [NEBParams(), NEBParams.paper()], ids=["default", "paper"])
def test_compiled_neb_is_the_python_neb_bit_for_bit(planned, params):
    problem, path = planned
    runs = []
    for on in (False, True):
        problem.checker.n_evaluations = 0
        sm = NEBSmoother(problem.checker, problem.objective, params, compiled=on)
        assert (sm._kernel_args(path.shape[1]) is not None) == on
        sweeps = 1 if path.shape[1] > 8 else 3  # the Python reference is slow at 12 robots
        res = sm.smooth(path, sweeps, np.random.default_rng(7))
        runs.append((res, problem.checker.n_evaluations))
    (py, n_py), (jit, n_jit) = runs
    _same_neb(py, jit)
    assert n_py == n_jit
    assert py.moves_applied > 0  # the comparison saw moves made, not only refused


@pytest.mark.parametrize("keep_mean", [False, True])
def test_compiled_shortcuts_are_the_python_shortcuts_bit_for_bit(planned, keep_mean):
    problem, path = planned
    prm = ShortcutParams(iterations=150, keep_mean=keep_mean)
    runs = []
    for on in (False, True):
        problem.checker.n_evaluations = 0
        sc = Shortcutter(problem.checker, problem.objective, prm, compiled=on)
        r = sc.shortcut(path, np.random.default_rng(3))
        runs.append((r, problem.checker.n_evaluations))
    (py, n_py), (jit, n_jit) = runs
    assert np.array_equal(py.path, jit.path)
    a, b = py.to_dict(), jit.to_dict()
    a.pop("time_s"), b.pop("time_s")
    assert a == b and n_py == n_jit
    assert py.accepted > 0


def test_the_work_edge_cost_is_compiled_alike(planned):
    problem, path = planned
    work = GCMObjective(problem.model, problem.space, edge_cost="work")
    outs = []
    for on in (False, True):
        r = NEBSmoother(problem.checker, work, compiled=on).smooth(
            path, 2, np.random.default_rng(1)
        )
        s = Shortcutter(problem.checker, work, ShortcutParams(iterations=30), compiled=on)
        outs.append((r.path, s.shortcut(r.path, np.random.default_rng(2)).path))
    assert all(np.array_equal(a, b) for a, b in zip(*outs, strict=True))


def test_the_kernels_stand_aside_where_they_would_not_reproduce_the_model():
    problem = build_problem("academic")
    args = compiled.compiled_model_args
    assert args(problem.checker, problem.objective, 4) is not None
    assert args(problem.checker, problem.objective, 13) is None  # LAPACK above 12 robots
    work = GCMObjective(problem.model, problem.space, edge_cost="work")
    assert args(problem.checker, work, 4)[1] is False  # the edge cost is passed on

    class Subclass(GCMObjective):
        pass

    assert args(problem.checker, Subclass(problem.model, problem.space), 4) is None


@pytest.mark.parametrize("n", [*range(0, 140), 255, 256, 257, 1000, 4099])
def test_pairwise_sum_is_numpy_sum(n):
    a = np.random.default_rng(n).normal(size=n) * 10.0 ** np.random.default_rng(n).uniform(-3, 3)
    assert compiled._pairwise_sum(a, 0, n) == np.sum(a)
    if n > 3:
        assert compiled._pairwise_sum(a, 2, n - 3) == np.sum(a[2 : n - 1])


@pytest.mark.slow
def test_warm_up_compiles_what_a_run_calls_and_the_cache_reloads(tmp_path):
    """On a fresh numba cache, ``warm_up`` leaves nothing for ``run_pipeline`` to compile inside
    its wall budget; a second process loads that cache (numba's cache crashes on loading some
    functions, recursive ones among them) and plans the same path."""
    code = (
        "import hashlib\n"
        "from numba.core import event\n"
        "from baselines.planning.pipeline import PipelineConfig, run_pipeline, warm_up\n"
        "cfg = PipelineConfig(time_limit=None, max_iterations=200_000)\n"
        "pb = cfg.build_problem('academic')\n"
        "warm_up(pb, cfg)\n"
        "with event.install_recorder('numba:compile') as rec:\n"
        "    r = run_pipeline(pb, cfg, seed=0)\n"
        "names = sorted({str(e.data['dispatcher']) for _, e in rec.buffer})\n"
        "print(names, hashlib.sha256(r.path.tobytes()).hexdigest())\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_CACHE_DIR": str(tmp_path)}
    outs = [
        subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
        for _ in range(2)
    ]
    for p in outs:
        assert p.returncode == 0, p.stderr[-2000:]
    assert outs[0].stdout.startswith("[] "), outs[0].stdout  # nothing compiled in the run
    assert outs[0].stdout == outs[1].stdout
    assert any(tmp_path.rglob("compiled.*.nbi"))  # the second process had a cache to load
