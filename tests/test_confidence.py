"""Does ``Motion.confidence`` predict the error? On the evaluation's gait sequences at 176×144
(every shared scene, 30 frames: 435 pairs), a confidence that means something ranks the pairs by
their end-point error: Spearman's rho between the two is clearly negative, and the most confident
decile's median error is below the least confident one's.

Measured (``python -m egocomp.lab.confidence``, docs/results/confidence.md): the default's
confidence (from the alignment's covariance) does. The paper estimate's inlier fraction correlates
*positively* with the error, so its test is an expected failure (strict: it fails the suite once
that confidence starts to rank the errors, so that the mark is taken off). The same assertions pass
for a residual cost ratio (:func:`egocomp.lab.confidence.cost_ratio`) on the paper's estimate, and
the default's confidence also singles out its gross errors on the random sequences.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("scipy")
pytest.importorskip("cv2")

from egocomp.lab import confidence, evaluation  # noqa: E402


@pytest.fixture(scope="module")
def gait(data_dir):
    """The gait pairs at 176×144 by method: ``egocomp`` (the default) and ``egocomp-seed``."""
    pairs = confidence.collect(sizes=(evaluation.SR4000,), workers=1, data_dir=data_dir)
    return {p.method: p for p in pairs}


def assert_ranks_the_error(score, error, bound):
    """Higher ``score``, lower ``error``: rho below ``bound`` and the top decile's median error
    below the bottom decile's."""
    rho, p = confidence._spearman(score, error)
    assert rho < bound, f"Spearman's rho {rho:.3f} (p = {p:.2g}) is not below {bound}"
    d = confidence.deciles(score, error)
    assert d[-1].median < d[0].median, f"top decile's median {d[-1].median:.2f} px >= bottom's {d[0].median:.2f} px"


@pytest.mark.slow
def test_the_default_confidence_ranks_the_gait_errors(gait):
    # Measured: rho -0.258 (p = 5e-08) over the 435 pairs, whose errors are sub-pixel.
    p = gait["egocomp"]
    assert len(p.confidence) == 435
    assert_ranks_the_error(p.confidence, p.quality_values, -0.2)


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="measured rho +0.314 (p = 4e-05); top decile's median error 1.98 px, bottom's 1.31 px: "
    "an inlier fraction of 1 comes most often from few estimates",
)
@pytest.mark.slow
def test_the_paper_estimate_confidence_ranks_the_gait_errors(gait):
    p = gait["egocomp-seed"]
    assert_ranks_the_error(p.confidence, p.quality_values, -0.2)


@pytest.mark.slow
def test_a_residual_cost_ratio_ranks_the_paper_estimate_errors(gait):
    p = gait["egocomp-seed"]
    assert len(p.candidate) == len(p.confidence) == 165
    # Measured: rho −0.832 (p = 1e-43) over the 165 estimated pairs.
    assert_ranks_the_error(p.candidate, p.quality_values, -0.6)


@pytest.mark.slow
def test_the_default_confidence_singles_out_its_gross_errors():
    """On the random sequences at 176×144 (motions up to ±10°, ±15 px) the default misses 3 pairs
    of 435 by more than 5 px, and they are the 3 least confident (measured: 0.31, 0.75 and 0.82;
    every other pair's confidence is above them)."""
    results = evaluation.evaluate(
        methods=("egocomp",), sizes=(evaluation.SR4000,), kinds=("random",), workers=1, progress=False
    )
    (p,) = confidence.from_results(results)
    conf, err = np.array(p.confidence), np.array(p.quality_values)
    gross = err > 5.0
    assert 1 <= gross.sum() <= 10
    assert conf[gross].max() < conf[~gross].min()
