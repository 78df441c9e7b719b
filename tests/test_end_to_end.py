"""End-to-end accuracy on the shared Middlebury scenes, against the paper's Table 1.

The protocol lives in :mod:`egocomp.lab.end_to_end` (``python -m egocomp.lab.end_to_end`` prints the table).
"""

from __future__ import annotations

import json
import subprocess
import sys

import egocomp
import numpy as np
import pytest
from egocomp.lab.end_to_end import PAPER_TABLE_1, SCENES, main, run_scene

PAIRS = 20
# With the default (linear) LR membership function these scenes have objects wholly in view; the
# others are single surfaces or bands that reach the frame's edge (see the README's limitations).
ESTIMABLE = ("tsukuba", "venus", "art", "dolls", "reindeer")
# A quadratic LR function (shape 2) sweeps more sharply, gives more thresholds, and so smaller
# objects: two more scenes become estimable.
ESTIMABLE_SHAPE2 = (*ESTIMABLE, "barn1", "cones")


def _run(config: egocomp.EstimatorConfig, scenes) -> dict:
    return {s: run_scene(s, config, PAIRS) for s in scenes}


# The default's paper-derived estimate alone: no working resolution, no alignment.
SEED = egocomp.EstimatorConfig(max_pixels=0, refine=False)


@pytest.fixture(scope="module")
def default_results() -> dict:
    return _run(egocomp.EstimatorConfig(), SCENES)


@pytest.fixture(scope="module")
def seed_results() -> dict:
    return _run(SEED, SCENES)


def _assert_within_table_1(results: dict, scenes, bounds) -> None:
    """Every pair of `scenes` estimated, their mean error below Table 1, each scene's below `bounds`."""
    errors = np.concatenate([results[s].errors for s in scenes])
    assert len(errors) == PAIRS * len(scenes), "every pair of these scenes is estimated"
    mean = errors.mean(axis=0)
    assert np.all(mean < PAPER_TABLE_1), f"mean |error| {mean} vs paper {PAPER_TABLE_1}"
    for s in scenes:
        e = results[s].errors.mean(axis=0)
        assert np.all(e < bounds), (s, e)


@pytest.mark.slow
def test_default_config_estimates_every_scene_within_the_papers_table_1(default_results):
    # The alignment carries the scenes whose objects all reach the frame's edge too.
    _assert_within_table_1(default_results, SCENES, (0.5, 1.0, 1.0))


@pytest.mark.slow
def test_the_paper_derived_estimate_beats_the_papers_table_1(seed_results):
    _assert_within_table_1(seed_results, ESTIMABLE, (1.0, 2.0, 2.0))


@pytest.mark.slow
def test_the_paper_derived_estimate_fails_cleanly_on_other_scenes_rather_than_guess(seed_results):
    for s in set(SCENES) - set(ESTIMABLE):
        r = seed_results[s]
        assert len(r.errors) == 0, f"{s} was expected to have no object wholly in view"
        assert r.failures == ["no object wholly in view in the previous frame"] * PAIRS


@pytest.mark.slow
def test_quadratic_membership_covers_seven_scenes_within_table_1():
    config = SEED.replace(shape_left=2.0, shape_right=2.0)
    results = _run(config, ESTIMABLE_SHAPE2)
    for s, r in results.items():
        assert len(r.errors) >= PAIRS // 2, f"{s}: {len(r.failures)} of {PAIRS} pairs not estimated"
    mean = np.concatenate([r.errors for r in results.values()]).mean(axis=0)
    assert np.all(mean < PAPER_TABLE_1), f"mean |error| {mean} vs paper {PAPER_TABLE_1}"


@pytest.mark.slow
def test_the_paper_as_written_is_measured_too():
    # EstimatorConfig.paper(): one ellipse per subband, angles only, type-2 fuzzy rejection. It
    # does not reach Table 1 here (measured 0.97° / 1.27 px / 1.46 px, see the README); this pins
    # those figures with a margin, so a regression in the paper's own path shows up.
    results = _run(egocomp.EstimatorConfig.paper(), ESTIMABLE)
    mean = np.concatenate([r.errors for r in results.values()]).mean(axis=0)
    assert np.all(mean < (1.2, 1.6, 1.8)), mean


@pytest.mark.slow
def test_the_lab_command_writes_the_table_make_results_reads(data_dir, tmp_path):
    out = tmp_path / "accuracy.json"
    argv = [sys.executable, "-m", "egocomp.lab.end_to_end", "--pairs", "1", "--data", str(data_dir), "--json", str(out)]
    r = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    assert doc["config"] == "default" and doc["pairs_per_scene"] == 1
    assert [s["scene"] for s in doc["scenes"]] == list(SCENES)
    assert doc["all"]["estimated"] == sum(s["estimated"] for s in doc["scenes"]) > 0
    assert r.stdout.splitlines()[-1].startswith("all ")


def test_the_lab_command_without_the_data_says_so_in_one_line(capsys):
    assert main(["--data", "/no/such/dir"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("python -m egocomp.lab.end_to_end: ") and "/no/such/dir" in err
    assert err.count("\n") == 1
