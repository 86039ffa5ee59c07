"""benchmarks/discounted_returns.py: the discounted sums, and a run on a real episode."""

import numpy as np
import pytest

from benchmarks.discounted_returns import discounted, main


def test_a_late_bonus_loses_to_early_progress_under_a_short_discount():
    early = np.r_[np.full(10, 1.0), np.zeros(290)]  # 10 early, then nothing
    late = np.r_[np.zeros(299), 50.0]  # a bonus 300 steps away
    short, long = discounted(early, [0.99, 0.999]), discounted(late, [0.99, 0.999])
    assert short[0.99] > long[0.99] and long[0.999] > short[0.999]
    assert discounted(late, [1.0])[1.0] == pytest.approx(50.0)


def test_main_prints_a_row_per_seed_and_policy(capsys):
    assert main(["--policies", "go-to-goal", "--env", "gcm_env/Open-v1", "--seeds", "5"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith("seed | policy") and len(lines) == 2
    seed, policy, steps, end, *values = (v.strip() for v in lines[1].split("|"))
    assert (seed, policy, end) == ("5", "go-to-goal", "success")
    g99, _, _, g1 = map(float, values)
    assert g99 < g1  # rewards positive on a success: discounting lowers them
