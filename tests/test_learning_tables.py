"""benchmarks/learning_tables.py: seeds, cached results, the table and its commit line."""

from __future__ import annotations

import json

import pytest

from benchmarks import learning_tables as lt


def _doc(seeds, success, compute_s, shield=None, spec=None, row="graph"):
    summary = {
        "episodes": len(seeds), "success_rate": success, "success_ci95": [0.1, 0.9],
        "violation_rate": 0.5, "violations_by_cause": {"obstacle": 1},
        "compute_s_median": compute_s,
    }  # fmt: skip
    if shield is not None:
        summary["shield_rate"] = shield
    spec = spec or lt.ROWS[row][0]
    return {"episodes": [{"seed": s} for s in seeds], "summary": summary, "spec": spec}


def test_seeds_parse_and_refuse():
    assert lt.parse_seeds("5-7") == [5, 6, 7] and lt.parse_seeds("1,4") == [1, 4]
    with pytest.raises(SystemExit, match="--seeds"):
        lt.parse_seeds("a-b")


def test_cached_rows_tabulate_with_compute_shares(tmp_path, capsys):
    seeds = [1, 2]
    (tmp_path / "n4").mkdir()
    (tmp_path / "n4" / "expert.json").write_text(json.dumps(_doc(seeds, 1.0, 2.0, row="expert")))
    (tmp_path / "n4" / "graph.json").write_text(json.dumps(_doc(seeds, 0.5, 0.02)))
    shielded = _doc(seeds, 0.5, 4.0, 0.25, row="graph+shield")
    (tmp_path / "n4" / "graph_shield.json").write_text(json.dumps(shielded))
    (tmp_path / "n4" / "local.json").write_text(json.dumps(_doc([9], 0.0, 0.1)))  # other seeds
    lt.main(["--seeds", "1-2", "--sizes", "4,10", "--out", str(tmp_path), "--cached"])
    text = (tmp_path / "table.md").read_text()
    assert text.strip() in capsys.readouterr().out  # the same table on stdout
    assert text.startswith("Commit ") and "--cached" in text
    lines = {line.split(" (")[0]: line for line in text.splitlines() if line.startswith("| ")}
    assert "1/100" in lines["| graph"] and "2.0 x" in lines["| graph+shield"]
    assert "| 25.0 |" in lines["| graph+shield"]
    assert "| local" not in lines  # its file holds other seeds: not this table's row
    assert "**10 robots** (never trained on)" in text and "no row evaluated" in text


def test_another_env_is_one_table_at_its_own_fleet(tmp_path, monkeypatch):
    seeds = [3]
    (tmp_path / "Forest-v1").mkdir()
    (tmp_path / "Forest-v1" / "graph.json").write_text(json.dumps(_doc(seeds, 0.25, 0.01)))
    lt.main(["--seeds", "3", "--env", "gcm_env/Forest-v1", "--out", str(tmp_path), "--cached"])
    text = (tmp_path / "table.md").read_text()
    assert "`gcm_env/Forest-v1`" in text and "**gcm_env/Forest-v1** (its own fleet" in text
    assert "robots**" not in text and "| graph (" in text  # --sizes unused
    # the kwargs of a fixed scenario name no fleet size; RandomForest's do
    monkeypatch.setattr(lt, "policy_task_config", lambda spec: {})
    assert lt.env_kwargs_for("expert", None, {"rays": "ring"}) == {
        "start_noise": 0.1, "task_config": {"rays": "ring"}
    }  # fmt: skip
    assert lt.env_kwargs_for("expert", 6, {})["generator_kwargs"] == {"n_robots": 6}


def test_a_cached_result_of_another_policy_is_not_this_rows(tmp_path):
    seeds = [1]
    (tmp_path / "n4").mkdir()
    other = _doc(seeds, 0.9, 0.02, spec="runs/some_other_graph")
    (tmp_path / "n4" / "graph.json").write_text(json.dumps(other))
    lt.main(["--seeds", "1", "--sizes", "4", "--rows", "graph", "--out", str(tmp_path), "--cached"])
    assert "| graph (" not in (tmp_path / "table.md").read_text()
    # pointed at that policy, the row reads the same file and names the policy it ran
    argv = ["--seeds", "1", "--sizes", "4", "--rows", "graph", "--out", str(tmp_path), "--cached"]
    lt.main([*argv, "--policy", "graph=runs/some_other_graph"])
    assert "| graph (`runs/some_other_graph`) | 1 | 90 %" in (tmp_path / "table.md").read_text()


def test_a_cached_result_behind_another_shield_is_not_this_rows(tmp_path):
    """A result evaluated behind the "hold" shield never stands in for a "brake" row (a copied
    or renamed file); documents older than the modes count as "hold" where shielded."""
    seeds = [1]
    (tmp_path / "n4").mkdir()
    hold = _doc(seeds, 0.9, 0.02, 0.2, row="graph-near+shield")
    (tmp_path / "n4" / "graph-near_brake.json").write_text(json.dumps(hold))
    argv = ["--seeds", "1", "--sizes", "4", "--out", str(tmp_path), "--cached"]
    lt.main([*argv, "--rows", "graph-near+brake"])
    assert "| graph-near+brake (" not in (tmp_path / "table.md").read_text()
    brake = {**hold, "shield": "brake"}
    (tmp_path / "n4" / "graph-near_brake.json").write_text(json.dumps(brake))
    lt.main([*argv, "--rows", "graph-near+brake"])
    assert "| graph-near+brake (" in (tmp_path / "table.md").read_text()
    assert lt._shield_of(hold) == "hold" and lt._shield_of(_doc(seeds, 0.5, 0.1)) is False


def test_a_cached_result_without_the_push_is_not_a_dither_rows(tmp_path):
    """A "+dither+brake" row reads only a result evaluated with its push; the table gives the
    share of steps with a push."""
    seeds = [1]
    (tmp_path / "n4").mkdir()
    plain = {**_doc(seeds, 0.9, 0.02, 0.05, row="graph-near+dither+brake"), "shield": "brake"}
    path = tmp_path / "n4" / "graph-near_dither_brake.json"
    path.write_text(json.dumps(plain))
    argv = ["--seeds", "1", "--sizes", "4", "--out", str(tmp_path), "--cached"]
    lt.main([*argv, "--rows", "graph-near+dither+brake"])
    assert "| graph-near+dither+brake (" not in (tmp_path / "table.md").read_text()
    pushed = {**plain, "dither": lt.DITHER}
    pushed["summary"] = {**plain["summary"], "dither_rate": 0.125}
    path.write_text(json.dumps(pushed))
    lt.main([*argv, "--rows", "graph-near+dither+brake"])
    (line,) = [x for x in (tmp_path / "table.md").read_text().splitlines() if "dither+brake (" in x]
    assert "| 5.0 | - | 12.5 |" in line


@pytest.mark.parametrize("bad", ["graph", "nosuchrow=models/x", "graph="])
def test_a_malformed_policy_override_names_itself(bad):
    with pytest.raises(SystemExit, match="--policy must be ROW=SPEC"):
        lt.parse_overrides([bad])


def test_expert_seeds_apply_to_the_expert_row_alone(tmp_path):
    """--expert-seeds: the expert row is read (or run) on its own seeds, the others on --seeds;
    an expert file on --seeds is then not this table's row."""
    (tmp_path / "n4").mkdir()
    (tmp_path / "n4" / "expert.json").write_text(json.dumps(_doc([1], 1.0, 2.0, row="expert")))
    (tmp_path / "n4" / "graph.json").write_text(json.dumps(_doc([1, 2, 3], 0.5, 0.2)))
    lt.main(["--seeds", "1-3", "--expert-seeds", "1", "--sizes", "4", "--out", str(tmp_path),
             "--cached", "--rows", "expert,graph"])  # fmt: skip
    text = (tmp_path / "table.md").read_text()
    assert "3 seeds (1-3; the expert 1: 1)" in text
    lines = {line.split(" (")[0]: line for line in text.splitlines() if line.startswith("| ")}
    assert "| 1 |" in lines["| expert"] and "1/10" in lines["| graph"]
    lt.main(["--seeds", "1-3", "--sizes", "4", "--out", str(tmp_path), "--cached"])
    assert "| expert" not in (tmp_path / "table.md").read_text()


def test_withdrawn_pushes_have_their_own_column(tmp_path):
    """A "+dither-hold+brake" row reads only a result with its push (withdrawn where unsafe);
    the pushes the shield's check withdrew are a column apart from its replacements."""
    (tmp_path / "n4").mkdir()
    doc = {**_doc([1], 0.9, 0.02, 0.05, row="graph-near+dither-hold+brake"), "shield": "brake"}
    doc["dither"] = lt.DITHER_HOLD_WITHDRAW
    doc["summary"] = {**doc["summary"], "fallback_rate": 0.025, "dither_rate": 0.125}
    (tmp_path / "n4" / "graph-near_dither-hold_brake.json").write_text(json.dumps(doc))
    argv = ["--seeds", "1", "--sizes", "4", "--out", str(tmp_path), "--cached"]
    lt.main([*argv, "--rows", "graph-near+dither-hold+brake,graph-near+dither-grow+brake"])
    table = (tmp_path / "table.md").read_text()
    (line,) = [x for x in table.splitlines() if "dither-hold+brake (" in x]
    assert "| 5.0 | 2.5 | 12.5 |" in line and "dither-grow+brake (" not in table


def test_a_brake_result_is_not_a_command_choice_rows(tmp_path):
    """The "-cmd" rows read only a result whose shield chose nearest the command."""
    (tmp_path / "n4").mkdir()
    doc = {**_doc([1], 0.9, 0.02, 0.05, row="graph-near+dither-grow+brake-cmd"), "shield": "brake"}
    doc["dither"] = lt.DITHER_GROW
    path = tmp_path / "n4" / "graph-near_dither-grow_brake-cmd.json"
    path.write_text(json.dumps(doc))
    argv = ["--seeds", "1", "--sizes", "4", "--out", str(tmp_path), "--cached"]
    lt.main([*argv, "--rows", "graph-near+dither-grow+brake-cmd"])
    assert "| graph-near+dither-grow+brake-cmd (" not in (tmp_path / "table.md").read_text()
    path.write_text(json.dumps({**doc, "shield": lt.BRAKE_CMD}))
    lt.main([*argv, "--rows", "graph-near+dither-grow+brake-cmd"])
    assert "| graph-near+dither-grow+brake-cmd (" in (tmp_path / "table.md").read_text()


def test_a_cached_result_in_other_forests_is_not_this_rows(tmp_path):
    """--density: a result read back must have run on the same env kwargs (a default-density
    result, or one without env kwargs, never stands in for a denser forest's row)."""
    (tmp_path / "n4").mkdir()
    path = tmp_path / "n4" / "expert.json"
    argv = ["--seeds", "1", "--sizes", "4", "--rows", "expert", "--out", str(tmp_path), "--cached"]
    default = {
        **_doc([1], 1.0, 2.0, row="expert"),
        "env_kwargs": lt.env_kwargs_for("expert", 4, lt.privileged_task_config()),
    }
    path.write_text(json.dumps(default))
    lt.main(argv)
    assert "| expert (" in (tmp_path / "table.md").read_text()
    lt.main([*argv, "--density", "0.1"])
    text = (tmp_path / "table.md").read_text()
    assert "| expert (" not in text and "density 0.1;" in text
    dense = {
        **default,
        "env_kwargs": lt.env_kwargs_for("expert", 4, lt.privileged_task_config(), 0.1),
    }
    assert dense["env_kwargs"]["generator_kwargs"] == {"n_robots": 4, "density": 0.1}
    path.write_text(json.dumps(dense))
    lt.main([*argv, "--density", "0.1"])
    assert "| expert (" in (tmp_path / "table.md").read_text()
    lt.main(argv)
    assert "| expert (" not in (tmp_path / "table.md").read_text()
    path.write_text(json.dumps(_doc([1], 1.0, 2.0, row="expert")))  # no env kwargs: the default
    lt.main([*argv, "--density", "0.1"])
    assert "| expert (" not in (tmp_path / "table.md").read_text()


@pytest.mark.parametrize("extra", [["--density", "0"], ["--density", "-1"],
                                   ["--density", "0.1", "--env", "gcm_env/Forest-v1"]])  # fmt: skip
def test_a_bad_density_is_refused(tmp_path, extra):
    with pytest.raises(SystemExit, match="--density must be a positive number"):
        lt.main(["--seeds", "1", "--sizes", "4", "--out", str(tmp_path), "--cached", *extra])
