"""The evaluation harness: the generated sequences carry exactly the motions they claim, Table 1's
statistics, failures kept as failures, and the ``egocomp evaluate`` command's outputs."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest
from egocomp import Failure, Motion
from egocomp.cli import main
from egocomp.lab import evaluation, methods
from egocomp.lab.evaluation import MethodRun, SensorEffects, SequenceResult, metrics


@pytest.fixture(scope="module")
def art(data_dir):
    return evaluation.load_scene("art", data_dir=data_dir)


def close(a: Motion, b: Motion, tol: float = 1e-9) -> bool:
    return all(
        math.isclose(x, y, abs_tol=tol) for x, y in ((a.rotation_deg, b.rotation_deg), (a.tx, b.tx), (a.ty, b.ty))
    )


# --- the generator -----------------------------------------------------------------------------


def test_gait_motions_compose_exactly(art):
    seq = evaluation.gait_sequence(*art, frames=30, size=evaluation.SR4000)
    assert len(seq.depths) == len(seq.images) == len(seq.absolute) == 30 and len(seq.inter) == 29
    assert seq.depths[0].shape == (144, 176) and seq.images[0].shape == (144, 176, 3)
    assert close(seq.absolute[0], Motion.identity())
    for k in range(1, 30):
        phi = 2 * math.pi * k / 30
        gait = Motion(3.0 * math.sin(phi), 8.0 * math.sin(phi), 4.0 * math.sin(2 * phi))
        assert close(seq.absolute[k], gait)
        m = seq.inter[k - 1]
        assert close(seq.absolute[k - 1].compose(m), seq.absolute[k])
        assert close(m.compose(m.inverse()), Motion.identity())
        assert np.allclose(
            m.matrix @ np.append(seq.absolute[k - 1].matrix, [[0, 0, 1]], axis=0), seq.absolute[k].matrix, atol=1e-9
        )


@pytest.mark.parametrize("size", [None, evaluation.SR4000])
def test_frames_are_the_first_one_warped_by_opencv(art, size):
    seq = evaluation.gait_sequence(*art, frames=12, size=size)
    first = seq.depths[0]
    h, w = first.shape
    for k in range(1, 12):
        a = seq.absolute[k]
        cv = cv2.warpAffine(first, a.matrix, (w, h), flags=cv2.INTER_NEAREST, borderValue=0)
        assert np.mean(cv != seq.depths[k]) < 0.005, k  # ties of nearest rounding only
        img = cv2.warpAffine(seq.images[0], a.matrix, (w, h), flags=cv2.INTER_LINEAR, borderValue=0)
        inside = cv2.warpAffine(np.ones((h, w), np.uint8), a.matrix, (w, h), flags=cv2.INTER_NEAREST) > 0
        diff = np.abs(img.astype(int) - seq.images[k].astype(int)).max(axis=2)
        assert np.mean(diff[cv2.erode(inside.astype(np.uint8), np.ones((3, 3))) > 0] > 1) < 0.005, k


def test_out_of_view_pixels_are_invalid(art):
    seq = evaluation.random_sequence(*art, frames=6, seed=3)
    h, w = seq.depths[0].shape
    ys, xs = np.mgrid[0:h, 0:w]
    for k in range(1, 6):
        a = seq.absolute[k]
        assert 0 < abs(a.rotation_deg) <= 10 and abs(a.tx) <= 15 and abs(a.ty) <= 15
        inv = a.inverse().matrix  # current-frame pixel → where it was in the first frame
        sx = inv[0, 0] * xs + inv[0, 1] * ys + inv[0, 2]
        sy = inv[1, 0] * xs + inv[1, 1] * ys + inv[1, 2]
        outside = (sx < -1) | (sx > w) | (sy < -1) | (sy > h)
        assert outside.sum() > 0.01 * h * w
        assert not seq.depths[k][outside].any(), k
    rotated = seq.depths[int(np.argmax([abs(a.rotation_deg) for a in seq.absolute]))]
    assert sum(rotated[y, x] == 0 for y in (0, -1) for x in (0, -1)) >= 2  # corners turned out of view


def test_sensor_effects_are_seeded_and_keep_invalid_invalid(art):
    disparity = art[0]
    sensor = SensorEffects(noise_levels=2.0, dropout=0.05, speckle=0.1)
    a = evaluation.gait_sequence(*art, frames=3, sensor=sensor, seed=7)
    b = evaluation.gait_sequence(*art, frames=3, sensor=sensor, seed=7)
    clean = evaluation.gait_sequence(*art, frames=3)
    assert all(np.array_equal(x, y) for x, y in zip(a.depths, b.depths))
    d, c = a.depths[0], clean.depths[0]
    assert np.array_equal(c, disparity)
    assert not d[c == 0].any()  # unknown stays unknown
    dropped = (d == 0) & (c != 0)
    assert 0.03 < dropped.mean() < 0.07
    assert 0.3 < np.mean(d[~dropped & (c != 0)] != c[~dropped & (c != 0)]) < 0.95
    with pytest.raises(ValueError, match="dropout"):
        SensorEffects(dropout=1.5)


def test_sizes_parse():
    assert evaluation.parse_size("176x144") == (176, 144) and evaluation.parse_size("native") is None
    assert evaluation.size_label((176, 144)) == "176x144"
    with pytest.raises(ValueError, match="WxH"):
        evaluation.parse_size("176")


# --- metrics -----------------------------------------------------------------------------------


def test_metrics_mean_population_variance_and_failures():
    nan = math.nan
    m = metrics(np.array([[1.0, 0.0, 2.0], [3.0, 2.0, 2.0], [nan, nan, nan], [2.0, 4.0, 2.0]]))
    assert m.pairs == 3 and m.failures == 1
    assert m.mean == pytest.approx((2.0, 2.0, 2.0))
    assert m.variance == pytest.approx((2 / 3, 8 / 3, 0.0))  # ddof = 0, the failed row not averaged
    one = metrics([[0.5, 1.5, 2.5]])
    assert one.mean == (0.5, 1.5, 2.5) and one.variance == (0.0, 0.0, 0.0) and one.failures == 0
    none = metrics([[nan, nan, nan], [nan, nan, nan]])
    assert none.pairs == 0 and none.failures == 2 and all(math.isnan(v) for v in none.mean + none.variance)


def _result(truth: list[Motion], estimates: list[Motion]) -> SequenceResult:
    absolute = [Motion.identity()]
    for m in truth:
        absolute.append(absolute[-1].compose(m))
    run = MethodRun("x", tuple(estimates), (1.0,) * len(estimates))
    return SequenceResult("s", "native", "gait", (10, 10), tuple(truth), tuple(absolute), {"x": run})


def test_failed_pairs_are_counted_not_averaged_and_enter_to_first_as_identity():
    truth = [Motion(1.0, 2.0, 0.0), Motion(-0.5, 1.0, 1.0), Motion(0.0, 0.0, 3.0)]
    failed = Motion.failed(Failure.NO_FIT, reason="boom")
    r = _result(truth, [Motion(1.5, 2.0, 0.5), failed, truth[2]])
    inter = r.errors("x", "inter")
    assert np.isnan(inter[1]).all() and inter[0] == pytest.approx([0.5, 0.0, 0.5])
    m = metrics(inter)
    assert m.failures == 1 and m.mean == pytest.approx((0.25, 0.0, 0.25))
    to_first = r.errors("x", "to-first")
    assert not np.isnan(to_first).any()
    expected = Motion(1.5, 2.0, 0.5).compose(truth[2])  # the failed pair is the identity
    got = r.runs["x"].to_first()[2]
    assert close(got, expected) and to_first.shape == (3, 3)
    perfect = _result(truth, truth)
    assert perfect.errors("x", "to-first") == pytest.approx(np.zeros((3, 3)), abs=1e-12)


def test_evaluate_reports_exceptions_as_failures(monkeypatch, data_dir):
    real, calls = methods.estimate, []

    def flaky(method, prev_depth, curr_depth, prev_image, curr_image):
        calls.append(method)
        if method == "orb" and calls.count("orb") in (2, 4):
            raise RuntimeError("flaky baseline")
        return real(method, prev_depth, curr_depth, prev_image, curr_image)

    monkeypatch.setattr(methods, "estimate", flaky)
    res = evaluation.evaluate(
        scenes=["art"],
        methods=["egocomp-type2", "orb"],  # the alias of "egocomp"
        sizes=[evaluation.SR4000],
        frames=6,
        workers=1,
        progress=False,
        data_dir=data_dir,
    )
    run = res.sequences[0].runs["orb"]
    n_failed = int(run.failed.sum())
    assert len(run.estimates) == 5 and n_failed >= 2
    assert [e.reason for e in run.estimates][1::2] == ["RuntimeError: flaky baseline"] * 2
    rows = {(r.method, r.motion_kind, r.scene): r for r in res.rows()}
    assert rows["orb", "inter", "all"].metrics.failures == n_failed
    assert rows["orb", "inter", "all"].metrics.pairs == 5 - n_failed
    assert rows["orb", "to-first", "art"].metrics.pairs == 5
    assert res.methods == ("egocomp", "orb")
    assert rows["egocomp", "inter", "all"].metrics.failures == 0
    with pytest.raises(ValueError, match="unknown method"):
        evaluation.evaluate(scenes=["art"], methods=["nope"], data_dir=data_dir)


# --- the command line --------------------------------------------------------------------------


@pytest.mark.slow
def test_cli_evaluate_quick_writes_tables_and_figures(tmp_path, data_dir, capsys):
    assert (
        main(
            [
                "evaluate",
                "--quick",
                "--size",
                "176x144",
                "--out",
                str(tmp_path),
                "--data",
                str(data_dir),
                "--no-progress",
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out
    for name in ("table1.md", "table1.csv", "table1.json"):
        assert (tmp_path / name).stat().st_size > 0
    scenes = evaluation.scene_names(data_dir=data_dir)[:2]
    assert (tmp_path / f"fig5_{scenes[0]}.png").stat().st_size > 0
    assert (tmp_path / f"fig8_{scenes[0]}_176x144.png").stat().st_size > 0
    doc = json.loads((tmp_path / "table1.json").read_text())
    assert doc["methods"] == list(methods.EVALUATION) and doc["frames"] == 8
    assert {r["method"] for r in doc["rows"]} == set(methods.EVALUATION)
    assert {s["scene"] for s in doc["sequences"]} == set(scenes)
    assert any("egocomp-reference" in n for n in doc["notes"])  # the reference ran on the first scene only
    for method in methods.EVALUATION:
        assert f"| {method} |" in printed
    md = (tmp_path / "table1.md").read_text()
    assert "per scene" in md and "motion to the first frame" in md
    lines = (tmp_path / "table1.csv").read_text().splitlines()
    assert lines[0].startswith("method,size,kind,scene,motion_kind,variable,mean,variance")
    assert len(lines) == 1 + 3 * len(doc["rows"])
