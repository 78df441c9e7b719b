"""egocomp.plot: the figures draw the data they are given (the CSV's columns, the failed frames,
the frames' thresholds, the fitted ellipses, the chosen frames), and the ``plot`` command writes
them or fails in one line."""

from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import subprocess
import sys

import cv2
import numpy as np
import pytest
from egocomp import (
    EstimatorConfig,
    Motion,
    compensate,
    estimate_motion,
    fit_ellipse,
    fuzziness_curve,
    local_maxima,
    plot,
    reference,
)
from egocomp import segment as segment_frame
from egocomp.data import load_sample
from egocomp.lab import MissingExtra

FAILURES = {3: "no_reference_objects", 4: "no_reference_objects", 7: "no_match", 8: ""}


def motion_rows(n: int = 12, *, timestamps: bool = True) -> list[dict[str, str]]:
    """Rows as ``egocomp stabilize`` writes them: strings, frames 3, 4, 7 and 8 not estimated."""
    rng = np.random.default_rng(5)
    rows = []
    x = y = a = 0.0
    for k in range(n):
        ok = k not in FAILURES
        dx, dy, da = map(float, rng.normal(size=3)) if ok else (0.0, 0.0, 0.0)
        x, y, a = x + dx, y + dy, a + da
        rows.append(
            {
                "frame": str(k),
                "timestamp": f"{1305031229.5 + k / 30:.6f}" if timestamps else "",
                "dx": repr(dx),
                "dy": repr(dy),
                "da": repr(da),
                "ok": "true" if ok else "false",
                "confidence": repr(float(rng.uniform())) if ok else "0.0",
                "failure": FAILURES.get(k, ""),
                "n_inliers": str(int(rng.integers(0, 30))),
                "x": repr(x),
                "y": repr(y),
                "a": repr(a),
                "smooth_x": repr(0.5 * x),
                "smooth_y": repr(0.5 * y),
                "smooth_a": repr(0.5 * a),
            }
        )
    return rows


def write_csv(path, rows, columns=plot.COLUMNS):
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(columns), extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    return path


@pytest.fixture
def motion_csv(tmp_path):
    return write_csv(tmp_path / "motions.csv", motion_rows())


def lines(fig):
    return {line.get_gid(): line for ax in fig.axes for line in ax.get_lines() if line.get_gid()}


def column(rows, name):
    return np.array([float(r[name]) for r in rows])


# --- the motion CSV ----------------------------------------------------------------------------


def test_read_motions_types_the_values(motion_csv):
    rows = plot.read_motions(motion_csv)
    assert len(rows) == 12
    assert rows[0]["frame"] == 0 and isinstance(rows[0]["frame"], int)
    assert rows[3]["ok"] is False and rows[3]["failure"] == "no_reference_objects"
    assert rows[8]["ok"] is False and rows[8]["failure"] is None
    assert rows[0]["ok"] is True and rows[0]["failure"] is None
    assert math.isclose(rows[1]["timestamp"], 1305031229.5 + 1 / 30, abs_tol=1e-6)


def test_a_csv_missing_a_column_is_a_value_error_naming_it(tmp_path):
    columns = [c for c in plot.COLUMNS if c not in ("confidence", "smooth_a")]
    path = write_csv(tmp_path / "m.csv", motion_rows(), columns)
    with pytest.raises(ValueError, match="lacks the columns confidence, smooth_a"):
        plot.read_motions(path)
    with pytest.raises(ValueError, match="confidence"):
        plot.trajectory(path)


def test_a_row_dict_missing_a_column_is_a_value_error_naming_it():
    rows = motion_rows()
    del rows[2]["ok"]
    with pytest.raises(ValueError, match=r"motions\[2\] lacks the column ok"):
        plot.estimates(rows)


def test_a_bad_value_names_its_line_and_column(tmp_path):
    rows = motion_rows()
    rows[1]["ok"] = "maybe"
    with pytest.raises(ValueError, match=r"line 3: ok must be true or false, got 'maybe'"):
        plot.read_motions(write_csv(tmp_path / "m.csv", rows))


# --- trajectory and estimates ------------------------------------------------------------------


def test_trajectory_lines_are_the_csv_columns(motion_csv):
    rows = motion_rows()
    drawn = lines(plot.trajectory(motion_csv))
    t = column(rows, "timestamp")
    assert set(drawn) == {"x", "y", "a", "smooth_x", "smooth_y", "smooth_a"}
    for name, line in drawn.items():
        np.testing.assert_array_equal(line.get_ydata(), column(rows, name))
        np.testing.assert_allclose(line.get_xdata(), t - t[0], atol=1e-9)


def test_trajectory_without_timestamps_is_over_the_frames():
    rows = motion_rows(timestamps=False)
    fig = plot.trajectory(rows)
    np.testing.assert_array_equal(lines(fig)["x"].get_xdata(), np.arange(12))
    assert fig.axes[-1].get_xlabel() == "frame"


def test_estimates_mark_the_failed_frames_by_kind(motion_csv):
    rows = motion_rows()
    fig = plot.estimates(motion_csv)
    t = column(rows, "timestamp") - float(rows[0]["timestamp"])
    ax_dx = fig.axes[0]
    marks = {c.get_gid(): c.get_offsets()[:, 0] for c in ax_dx.collections}
    assert set(marks) == {"failed:no_reference_objects", "failed:no_match", "failed:not estimated"}
    np.testing.assert_allclose(marks["failed:no_reference_objects"], t[[3, 4]], atol=1e-9)
    np.testing.assert_allclose(marks["failed:no_match"], t[[7]], atol=1e-9)
    np.testing.assert_allclose(marks["failed:not estimated"], t[[8]], atol=1e-9)
    drawn = lines(fig)
    assert set(drawn) == {"dx", "dy", "da", "confidence"}
    for name, line in drawn.items():
        expected = column(rows, name)
        expected[list(FAILURES)] = np.nan  # the line breaks at every frame not estimated
        np.testing.assert_array_equal(line.get_ydata(), expected)
    # Each kind has one colour on every axis.
    for gid in marks:
        colours = {tuple(c.get_facecolor()[0]) for ax in fig.axes for c in ax.collections if c.get_gid() == gid}
        assert len(colours) == 1


# --- one frame pair ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def frames():
    disparity, _ = load_sample()
    move = Motion(6.0, 12.0, -8.0, shape=disparity.shape)
    # The scene moved by `move`: the current frame is the previous one carried by it.
    return disparity, compensate(disparity, move.inverse(), interpolation="nearest")


@pytest.fixture(scope="module", params=["default", "paper"])
def drawn_pair(request, frames):
    config = EstimatorConfig() if request.param == "default" else EstimatorConfig.paper()
    return config, plot.pair(*frames, config=config)


def axes_by_label(fig):
    return {ax.get_label(): ax for ax in fig.axes}


def test_pair_thresholds_are_the_frames_sweep_maxima(drawn_pair, frames):
    config, fig = drawn_pair
    axes = axes_by_label(fig)
    for name, depth in zip(("prev", "curr"), frames):
        seg = segment_frame(depth, config=config)
        hist = np.bincount(seg.levels[seg.valid], minlength=256)
        curve = fuzziness_curve(
            hist,
            fuzziness=config.fuzziness,
            alpha=config.alpha,
            shape_left=config.shape_left,
            shape_right=config.shape_right,
        )
        expected = local_maxima(curve, min_prominence=config.min_prominence, min_separation=config.min_separation)
        assert len(expected) >= 2
        (marks,) = [line for line in axes[f"curve:{name}:measure"].get_lines() if line.get_gid() == "thresholds"]
        np.testing.assert_array_equal(marks.get_xdata(), expected)
        np.testing.assert_allclose(marks.get_ydata(), curve[expected])


def test_pair_title_gives_the_estimate(drawn_pair, frames):
    config, fig = drawn_pair
    motion = estimate_motion(*frames, config=config)
    assert motion.ok
    assert f"estimated {motion.rotation_deg:.2f}°, ({motion.tx:.2f}, {motion.ty:.2f}) px" in fig.get_suptitle()


def points_of(ax, label, level, subband):
    """The drawn points of one point set: a subband's, or (subband "HVD") its level's union."""
    wanted = {f"points:{label}:{level}:{s}" for s in subband}
    return np.concatenate([c.get_offsets() for c in ax.collections if c.get_gid() in wanted])


def test_pair_ellipses_are_the_fits_of_the_drawn_points(drawn_pair):
    config, fig = drawn_pair
    axes = axes_by_label(fig)
    for name in ("prev", "curr"):
        ax = axes[f"points:{name}"]
        ellipses = [p for p in ax.patches if (p.get_gid() or "").startswith("ellipse:")]
        assert len(ellipses) >= 10
        for patch in ellipses:
            _, label, level, subband = patch.get_gid().split(":")
            assert subband == ("HVD" if config.point_sets == "level" else subband)
            fit = fit_ellipse(points_of(ax, label, level, subband))
            assert fit is not None
            np.testing.assert_allclose(patch.center, fit.centre, rtol=0, atol=1e-9)
            # The major axis as drawn, in image coordinates (y down), turns counter-clockwise on
            # screen by the fit's angle.
            origin, end = patch.get_patch_transform().transform([(0.0, 0.0), (1.0, 0.0)])
            angle = math.radians(fit.angle_deg)
            np.testing.assert_allclose(end - origin, fit.semi_major * np.array([math.cos(angle), -math.sin(angle)]))
            assert math.isclose(patch.height / 2, fit.semi_minor)


def test_pair_points_are_stage_4s_point_sets(drawn_pair, frames):
    config, fig = drawn_pair
    ax = axes_by_label(fig)["points:prev"]
    seg = segment_frame(frames[0], config=config)
    complete = [o for o in seg.objects if o.complete]
    assert complete
    for obj in complete:
        ref = reference.RefObject(**dataclasses.asdict(obj))
        for level, subband, points in reference.object_points(seg.levels, seg.labels, ref, config):
            drawn = points_of(ax, obj.label, level, subband)
            assert sorted(map(tuple, drawn)) == sorted(map(tuple, points))
    incomplete = {o.label for o in seg.objects if not o.complete}
    assert not any(int(c.get_gid().split(":")[1]) in incomplete for c in ax.collections if c.get_gid())


# --- the contact sheet -------------------------------------------------------------------------


def image_axes(fig):
    return [ax for ax in fig.axes if ax.images]


@pytest.mark.parametrize("colour", [False, True])
def test_contact_sheet_shows_the_chosen_frames(colour):
    rng = np.random.default_rng(1)
    shape = (24, 32, 3) if colour else (24, 32)
    before = [rng.integers(0, 256, shape, dtype=np.uint8) for _ in range(10)]
    after = [rng.integers(0, 256, shape, dtype=np.uint8) for _ in range(10)]
    fig = plot.contact_sheet(before, after, n=4)
    shown = image_axes(fig)
    assert len(shown) == 8
    chosen = [0, 3, 6, 9]  # evenly spaced from the first to the last
    for ax, (frames, k) in zip(shown, [(before, k) for k in chosen] + [(after, k) for k in chosen]):
        expected = frames[k][..., ::-1] if colour else frames[k]  # BGR shown as RGB
        np.testing.assert_array_equal(ax.images[0].get_array(), expected)
        assert ax.get_title() == f"{'before' if frames is before else 'after'}, frame {k}"


def test_contact_sheet_with_fewer_frames_than_n_shows_them_all():
    frames = [np.full((8, 8), v, np.uint8) for v in (0, 100, 200)]
    assert len(image_axes(plot.contact_sheet(frames, frames))) == 6


def test_contact_sheet_checks_its_frames():
    a = [np.zeros((8, 8), np.uint8)] * 3
    with pytest.raises(ValueError, match="as many images, got 3 and 2"):
        plot.contact_sheet(a, a[:2])
    with pytest.raises(TypeError, match=r"after\[1\] must be a uint8"):
        plot.contact_sheet(a, [a[0], np.zeros((8, 8)), a[0]])
    with pytest.raises(ValueError, match="n must be at least 1, got 0"):
        plot.contact_sheet(a, a, n=0)


# --- without matplotlib, and the command -------------------------------------------------------


def test_import_does_not_import_matplotlib():
    code = "import sys, egocomp, egocomp.plot; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_without_matplotlib_a_figure_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib.figure", None)  # its import now fails
    with pytest.raises(MissingExtra, match=r"pip install 'egocomp\[plot\]'"):
        plot.trajectory(motion_rows())


def run(argv):
    parser = argparse.ArgumentParser(prog="egocomp")
    plot.add_parser(parser.add_subparsers(dest="command", required=True))
    return plot.main(parser.parse_args(argv))


def test_main_writes_the_stream_figures(motion_csv, tmp_path, capsys):
    out = tmp_path / "figures"
    assert run(["plot", str(motion_csv), "-o", str(out)]) == 0
    for name in ("trajectory.png", "estimates.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "trajectory.png" in capsys.readouterr().out


@pytest.mark.parametrize("suffix", [".npy", ".png"])
def test_main_writes_the_pair_figure(frames, tmp_path, suffix):
    paths = []
    for name, depth in zip(("prev", "curr"), frames):
        # A uint16 range frame, as a depth camera writes it: nearer = smaller.
        range_mm = np.where(depth > 0, 60000 // np.maximum(depth.astype(np.int64), 1), 0).astype(np.uint16)
        path = tmp_path / f"{name}{suffix}"
        if suffix == ".npy":
            np.save(path, range_mm)
        else:
            assert cv2.imwrite(str(path), range_mm)
        paths.append(str(path))
    assert run(["plot", "--pair", *paths, "-o", str(tmp_path)]) == 0
    assert (tmp_path / "pair.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_main_names_a_missing_file(motion_csv, tmp_path, capsys):
    missing = tmp_path / "nowhere.png"
    assert run(["plot", "--pair", str(motion_csv), str(missing), "-o", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(missing) in err
    assert run(["plot", str(tmp_path / "gone.csv")]) == 2
    assert "gone.csv" in capsys.readouterr().err


def test_main_without_inputs_or_with_a_bad_csv_fails_in_one_line(tmp_path, capsys):
    assert run(["plot", "-o", str(tmp_path)]) == 2
    assert "give a motion CSV" in capsys.readouterr().err
    bad = write_csv(tmp_path / "bad.csv", motion_rows(), plot.COLUMNS[:-1])
    assert run(["plot", str(bad), "-o", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "smooth_a" in err


def test_the_plots_do_not_import_the_reference():
    # The product draws what the core computes; the NumPy oracle is the tests' alone.
    code = "import sys, egocomp.plot; print('egocomp.reference' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
