"""Behaviour bit-identical: the planning chain's paths and the expert's episodes hash as recorded.

The digests in ``tests/data/fingerprints.json`` were recorded before the rooms refactor
(``python tests/fingerprint.py --write``). A change that means to alter the planner or the
expert re-records them and says so in its commit; any other change must leave them alone.
"""

from __future__ import annotations

import json

import pytest

import gcm_env  # noqa: F401 - registers the ids
from tests import fingerprint as fp

RECORDED = json.loads(fp.FILE.read_text())


@pytest.mark.slow
@pytest.mark.parametrize("case", fp.PIPELINE_CASES, ids=fp.case_key)
def test_pipeline_paths_are_bit_identical(case):
    assert fp.pipeline_fingerprint(*case) == RECORDED["pipeline " + fp.case_key(case)]


@pytest.mark.slow
@pytest.mark.parametrize("case", fp.EXPERT_CASES, ids=fp.case_key)
def test_expert_episodes_are_bit_identical(case):
    assert fp.expert_fingerprint(*case) == RECORDED["expert " + fp.case_key(case)]
