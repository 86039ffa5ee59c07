"""The one --seeds parser of gcm evaluate and gcm bench (issue 16: sized before it is built)."""

from __future__ import annotations

import argparse
import tracemalloc

import pytest

from baselines.cli import main as gcm
from baselines.cli.seeds import MAX_SEED, MAX_SEEDS, parse_seeds


def test_forms():
    assert parse_seeds("3-5") == [3, 4, 5]
    assert parse_seeds("1,7,10-11") == [1, 7, 10, 11]
    assert parse_seeds("5") == [5]
    assert parse_seeds("5", bare_count=True) == [0, 1, 2, 3, 4]
    assert parse_seeds("9,2", bare_count=True) == [9, 2]  # a list keeps its order
    assert parse_seeds(f"{MAX_SEED}") == [MAX_SEED]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("0-99999999999", "names 100000000000 seeds, at most"),
        ("0-5,10-99999999999", "at most"),
        (f"0-{MAX_SEEDS}", f"names {MAX_SEEDS + 1} seeds"),
        ("99999999999999999999999", "goes beyond"),
        ("5-3", "A <= B"),
        ("a", "is not N or A-B"),
        ("-2", "is not N or A-B"),
        ("1,,2", "is not N or A-B"),
        ("1.5", "is not N or A-B"),
        ("1,1", "lists seed 1 twice"),
        ("0-10,5-6", "lists seed 5 twice"),
    ],
)
def test_refused_in_one_line_before_any_list_is_built(text, message):
    tracemalloc.start()
    try:
        with pytest.raises(argparse.ArgumentTypeError, match=message) as e:
            parse_seeds(text)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 1_000_000 and "\n" not in str(e.value)
    with pytest.raises(argparse.ArgumentTypeError):
        parse_seeds(text, bare_count=True)


def test_a_count_of_zero_or_too_many_is_refused():
    with pytest.raises(argparse.ArgumentTypeError, match="count must be >= 1"):
        parse_seeds("0", bare_count=True)
    with pytest.raises(argparse.ArgumentTypeError, match="at most"):
        parse_seeds("99999999999", bare_count=True)


@pytest.mark.parametrize("command", ["evaluate", "bench"])
def test_both_commands_refuse_a_huge_range_with_exit_2(command, tmp_path, capsys):
    args = {
        "evaluate": ["evaluate", "go-to-goal", "--env", "gcm_env/Academic-v1"],
        "bench": ["bench", "--planners", "trrt", "--db", str(tmp_path / "b.db")],
    }[command]
    assert gcm([*args, "--seeds", "0-99999999999"]) == 2
    err = capsys.readouterr().err
    assert "at most 100000" in err and not (tmp_path / "b.db").exists()
