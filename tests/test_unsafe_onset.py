"""benchmarks/unsafe_onset.py: the brake check of a policy's own actions, recorded unapplied."""

from __future__ import annotations

import json

import pytest

from benchmarks import unsafe_onset


def test_every_collision_is_announced_by_the_check_on_its_last_step(tmp_path):
    """The brake check is exact for the kinematic fleet, so the action that leads into an
    obstacle fails it: a violation's final run of failing steps is at least one."""
    out = tmp_path / "onset.json"
    doc = unsafe_onset.main(["go-to-goal", "--robots", "3", "--seeds", "7-9", "--out", str(out)])
    assert json.loads(out.read_text()) == json.loads(json.dumps(doc))
    bad = [r for r in doc["episodes"] if r["cause"] not in ("", "success")]
    assert bad, "go-to-goal flies into the forest on these maps"
    for r in bad:
        assert 1 <= r["final_run"] <= r["failing_before"] <= r["failing_steps"]
        assert r["went_wrong_at"] == r["steps"] - 1 or r["cause"] == "goal_without_connectivity"
    s = doc["summary"]
    assert s["episodes"] == 3 and sum(len(v) for v in s["final_runs_by_cause"].values()) == len(bad)
    with pytest.raises(SystemExit, match="--robots"):
        unsafe_onset.main(["go-to-goal", "--robots", "1"])
