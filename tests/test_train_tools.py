"""train/results_table.py and train/plot_curves.py on small files of the real formats."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from baselines.data.evaluate import evaluate

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def test_results_table_row(tmp_path, capsys):
    from train.results_table import main

    doc = evaluate("go-to-goal", "gcm_env/Academic-v1", [7], {"start_noise": 0.1})
    path = tmp_path / "e.json"
    path.write_text(json.dumps(doc))
    main([str(path)])
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 3 and lines[2].startswith("| go-to-goal | Academic-v1 | 1 |")


def test_plot_curves_writes_a_png(tmp_path):
    pytest.importorskip("matplotlib")
    from train.plot_curves import main

    run = tmp_path / "run"
    run.mkdir()
    curve = [{"env_steps": 100, "success_rate": 0.0}, {"env_steps": 200, "success_rate": 0.4}]
    (run / "curve.json").write_text(json.dumps(curve))
    out = tmp_path / "c.png"
    rounds = [{"round": 1, "clone_success": 0.0, "clone_steps": 50},
              {"round": 2, "clone_success": 1.0, "clone_steps": 80}]  # fmt: skip
    (run / "eval.json").write_text(json.dumps({"summary": {"dagger": rounds}}))
    main(
        ["--run", f"PPO={run}", "--dagger", f"DAgger={run}", "--level", "BC=0.5", "--out", str(out)]
    )
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(SystemExit):  # a run without DAgger rounds
        (run / "eval.json").write_text(json.dumps({"summary": {}}))
        main(["--dagger", f"DAgger={run}", "--out", str(tmp_path / "d.png")])
