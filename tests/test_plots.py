"""Tests of the plan figures (baselines/planning/plots.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from baselines.planning.plots import load_plan, plot_plan
from gcm_env.scenario import load_scenario

PNG = b"\x89PNG\r\n\x1a\n"


def _write_plan(path, scenario: str = "academic", raw: bool = True):
    s = load_scenario("academic")
    m = 6
    t = np.linspace(0.0, 1.0, m)[:, None, None]
    shift = np.array([0.0, 0.0, 0.5, 0.0])
    smooth = s.start[None] + t * shift[None, None]
    plan = {
        "scenario": scenario,
        "seed": 0,
        "waypoints": smooth.tolist(),
        "times": np.linspace(0.0, 2.0, m).tolist(),
        "lambda2": np.full(m, 2.0).tolist(),
        "cost": np.full(m, 16.5).tolist(),
    }
    if raw:
        noisy = smooth.copy()
        noisy[1:-1, :, 0] += 0.2
        plan["raw_waypoints"] = noisy.tolist()
    path.write_text(json.dumps(plan))
    return path


def test_figures_are_written(tmp_path):
    plan = _write_plan(tmp_path / "PLAN.json")
    files = plot_plan(plan, tmp_path / "figs", n_samples=200)
    assert [f.name for f in files] == ["paths.png", "cost.png", "adjacency.png"]
    for f in files:
        data = f.read_bytes()
        assert data.startswith(PNG) and len(data) > 10_000
    assert not [p for p in (tmp_path / "figs").iterdir() if p.name.startswith(".")]


def test_unknown_scenario_still_draws_paths_and_cost(tmp_path):
    plan = _write_plan(tmp_path / "PLAN.json", scenario="no-such-scenario", raw=False)
    files = plot_plan(plan, tmp_path / "figs")
    assert [f.name for f in files] == ["paths.png", "cost.png"]
    assert all(f.stat().st_size > 0 for f in files)


def test_bad_plan_is_reported(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"scenario": "academic"}))
    with pytest.raises(ValueError, match="waypoints"):
        load_plan(bad)
    bad.write_text(json.dumps({"scenario": "academic", "waypoints": [[1, 2, 3]]}))
    with pytest.raises(ValueError, match="shape"):
        load_plan(bad)
