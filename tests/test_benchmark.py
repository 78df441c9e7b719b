"""``egocomp bench``: Table 2's outputs hold consistent numbers, each thread setting really runs in a
child with its thread count, and bad arguments are refused by name."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
import os
import re
import statistics

import pytest
from egocomp.cli import main
from egocomp.lab import benchmark, real

QUICK_PAIRS = sum(n - 1 for n in benchmark.QUICK_FRAMES)


@pytest.fixture(scope="module")
def quick(tmp_path_factory, data_dir):
    """``egocomp bench --quick`` run once: (its output directory, its stdout, the parent's thread
    environment before and after)."""
    out = tmp_path_factory.mktemp("bench")
    before = {k: os.environ.get(k) for k in benchmark.THREAD_ENV}
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        code = main(["bench", "--quick", "--out", str(out), "--data", str(data_dir), "--no-progress"])
    assert code == 0
    return out, stdout.getvalue(), (before, {k: os.environ.get(k) for k in benchmark.THREAD_ENV})


@pytest.mark.slow
def test_quick_json_has_the_settings_machine_and_a_row_per_size_threads_method(quick):
    out, _, _ = quick
    doc = json.loads((out / "bench.json").read_text(encoding="utf-8"))
    assert set(doc["machine"]) >= {"cpu", "cores", "python", "numpy", "opencv", "egocomp"}
    assert doc["machine"]["cores"] == os.cpu_count() and doc["machine"]["cpu"]
    s = doc["settings"]
    assert s["sizes"] == ["176x144"] and s["threads"] == ["1", "all"] and s["frames"] == [4, 5]
    assert s["methods"] == list(benchmark.QUICK_METHODS) and s["runs"] == 1 and s["scene"] == "reindeer"
    assert s["runs_per_method"] == {m: 1 for m in benchmark.QUICK_METHODS}
    keys = [(r["size"], r["threads"], r["method"]) for r in doc["rows"]]
    assert keys == [("176x144", t, m) for t in ("1", "all") for m in benchmark.QUICK_METHODS]
    assert doc["paper_table2_ms"]["Proposed"] == {"min": 151, "max": 160, "average": 156}


@pytest.mark.slow
def test_quick_rows_are_consistent_with_their_runs(quick):
    out, _, _ = quick
    doc = json.loads((out / "bench.json").read_text(encoding="utf-8"))
    ego = {(r["size"], r["threads"]): r["median_ms"] for r in doc["rows"] if r["method"] == "egocomp"}
    for r in doc["rows"]:
        means = [x["mean_ms"] for x in r["per_run"]]
        assert sorted((x["frames"], x["run"]) for x in r["per_run"]) == [(4, 1), (5, 1)], r["method"]
        assert all(m > 0 and math.isfinite(m) for m in means)
        assert r["min_ms"] == min(means) and r["max_ms"] == max(means)
        assert r["median_ms"] == pytest.approx(statistics.median(means), rel=1e-12)
        assert r["average_ms"] == pytest.approx(statistics.fmean(means), rel=1e-12)
        assert r["min_ms"] <= r["median_ms"] <= r["max_ms"]
        assert r["min_ms"] <= r["average_ms"] <= r["max_ms"]
        assert r["pairs"] == QUICK_PAIRS == sum(x["pairs"] for x in r["per_run"])
        assert r["failures"] == sum(x["failures"] for x in r["per_run"]) == 0, r["method"]
        assert r["ratio"] == pytest.approx(r["median_ms"] / ego[r["size"], r["threads"]], rel=1e-12)
        if r["method"] == "egocomp":
            assert r["ratio"] == 1.0
    medians = {(r["threads"], r["method"]): r["median_ms"] for r in doc["rows"]}
    speedups = {sp["method"]: sp["speedup"] for sp in doc["speedups"]}
    assert set(speedups) == {"egocomp", "egocomp-sequence"}
    for method, speedup in speedups.items():
        assert speedup == pytest.approx(medians["1", method] / medians["all", method], rel=1e-12)


@pytest.mark.slow
def test_each_thread_setting_ran_in_a_child_with_its_thread_count(quick):
    out, _, (env_before, env_after) = quick
    children = {c["threads"]: c for c in json.loads((out / "bench.json").read_text(encoding="utf-8"))["children"]}
    assert set(children) == {"1", "all"}
    one, every = children["1"], children["all"]
    assert one["pid"] != os.getpid() and every["pid"] not in (os.getpid(), one["pid"])
    assert one["env"] == {k: "1" for k in benchmark.THREAD_ENV} and one["cv2_threads"] == 1
    cores = os.cpu_count()
    assert every["n_threads"] == cores and every["env"] == {k: str(cores) for k in benchmark.THREAD_ENV}
    assert every["cv2_threads"] == cores
    if one["process_threads"] is not None:  # /proc/self/task: the main thread and one pool thread at most
        assert one["process_threads"] <= 2, one
    assert env_after == env_before  # the parent's environment is left as it was


def _table(md: str, title: str) -> dict[str, list[str]]:
    """The rows of the Markdown table under the heading that starts with ``title``, by method."""
    lines = md.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(title))
    assert lines[start + 2] == "| method | runs | min | max | average | median ms/frame | × egocomp | failures |"
    rows = {}
    for line in lines[start + 4 :]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0]] = cells[1:]
    return rows


@pytest.mark.slow
def test_quick_markdown_matches_the_json_and_is_printed(quick):
    out, stdout, _ = quick
    md = (out / "bench.md").read_text(encoding="utf-8")
    assert md in stdout
    doc = json.loads((out / "bench.json").read_text(encoding="utf-8"))
    cores = os.cpu_count()
    titles = {
        "1": "### Table 2 — ms per frame at 176x144, 1 thread (",
        "all": f"### Table 2 — ms per frame at 176x144, all cores ({cores} thread",
    }
    for threads, title in titles.items():
        table = _table(md, title)
        assert list(table) == list(benchmark.QUICK_METHODS)
        for r in (r for r in doc["rows"] if r["threads"] == threads):
            runs, lo, hi, avg, median, ratio, failures = table[r["method"]]
            assert runs == "1" and failures == f"0/{QUICK_PAIRS}"
            for text, v in ((lo, r["min_ms"]), (hi, r["max_ms"]), (avg, r["average_ms"]), (median, r["median_ms"])):
                assert float(text) == pytest.approx(v, abs=0.05)
            assert float(ratio) == pytest.approx(r["ratio"], abs=0.005)
    assert "MATLAB, AMD 2.3 GHz" in md and "| Proposed | 151 | 160 | 156 |" in md
    assert "| SIFT | 363 | 381 | 370 |" in md and "| ICP | 1472 | 1525 | 1490 |" in md
    assert re.search(r"egocomp-sequence at 176x144: all cores \(\d+ threads?\) is \d+\.\d\d×", md)


@pytest.mark.slow
def test_progress_goes_to_stderr_unless_turned_off(tmp_path, data_dir, capfd):
    args = ["bench", "--quick", "--threads", "1", "--methods", "egocomp", "--data", str(data_dir)]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    assert "pairs" in capfd.readouterr().err  # written by the child, on the inherited stderr
    assert main([*args, "--out", str(tmp_path / "b"), "--no-progress"]) == 0
    assert capfd.readouterr().err == ""
    doc = json.loads((tmp_path / "b" / "bench.json").read_text(encoding="utf-8"))
    assert [r["method"] for r in doc["rows"]] == ["egocomp"] and doc["speedups"] == []


@pytest.mark.slow
def test_the_reference_has_its_own_runs_and_frames(tmp_path, data_dir):
    args = [
        "bench",
        "--quick",
        "--threads",
        "1",
        "--methods",
        "egocomp,egocomp-reference",
        "--runs",
        "2",
        "--reference-runs",
        "1",
        "--reference-pairs",
        "2",
        "--out",
        str(tmp_path),
        "--data",
        str(data_dir),
        "--no-progress",
    ]
    assert main(args) == 0
    doc = json.loads((tmp_path / "bench.json").read_text(encoding="utf-8"))
    assert doc["settings"]["runs_per_method"] == {"egocomp": 2, "egocomp-reference": 1}
    rows = {r["method"]: r for r in doc["rows"]}
    assert sorted((x["frames"], x["run"]) for x in rows["egocomp"]["per_run"]) == [(4, 1), (4, 2), (5, 1), (5, 2)]
    assert rows["egocomp"]["pairs"] == 2 * QUICK_PAIRS and rows["egocomp"]["runs"] == 2
    ref = rows["egocomp-reference"]
    assert [(x["frames"], x["run"], x["pairs"]) for x in ref["per_run"]] == [(4, 1, 2), (5, 1, 2)]
    assert ref["runs"] == 1 and ref["pairs"] == 4 and ref["failures"] == 0
    assert ref["ratio"] > 1  # NumPy is slower than the core
    md = (tmp_path / "bench.md").read_text(encoding="utf-8")
    assert "| egocomp-reference | 1 |" in md and "| egocomp | 2 |" in md
    assert "egocomp-reference (NumPy, the stand-in for the paper's MATLAB): 1 run, timed on the first 2 frames" in md


@pytest.mark.slow
def test_the_threads_sequence_and_stream_methods_estimate_every_pair_and_say_so(tmp_path, data_dir):
    args = [
        "bench",
        "--quick",
        "--threads",
        "1",
        "--methods",
        "egocomp,egocomp-2-python-threads,egocomp-sequence-estimate,egocomp-stabilizer",
        "--out",
        str(tmp_path),
        "--data",
        str(data_dir),
        "--no-progress",
    ]
    assert main(args) == 0
    doc = json.loads((tmp_path / "bench.json").read_text(encoding="utf-8"))
    rows = {r["method"]: r for r in doc["rows"]}
    two = rows["egocomp-2-python-threads"]
    assert two["pairs"] == QUICK_PAIRS and two["failures"] == 0  # every pair, in both threads
    for method in ("egocomp-sequence-estimate", "egocomp-stabilizer"):
        assert rows[method]["pairs"] == QUICK_PAIRS and rows[method]["failures"] == 0, method
    md = (tmp_path / "bench.md").read_text(encoding="utf-8")
    ratio = rows["egocomp"]["median_ms"] / two["median_ms"]
    assert f"two Python threads give {ratio:.2f}× one thread's throughput" in md
    assert "- egocomp-sequence-estimate: egocomp.estimate_sequence alone, without compensating" in md
    assert "- egocomp-stabilizer: egocomp.Stabilizer.process(depth, gray) frame by frame" in md


def _real_rows_are_consistent(real: dict, pairs: int, runs: int) -> None:
    """The real rows' structure: a row per (size, method), positive ms, the ratio to egocomp."""
    assert real["recording"] == "tum_fr1_rpy" and real["native"] == "640x480" and real["frames"] == pairs + 1
    assert real["child"]["env"] == {k: "1" for k in benchmark.THREAD_ENV} and real["child"]["cv2_threads"] == 1
    sizes = [benchmark.size_label(s) for s in benchmark.REAL_SIZES]
    keys = [(r["size"], r["method"]) for r in real["rows"]]
    assert keys == [(s, m) for s in sizes for m in benchmark.REAL_METHODS]
    ego = {r["size"]: r["median_ms"] for r in real["rows"] if r["method"] == "egocomp"}
    for r in real["rows"]:
        assert r["runs"] == runs and r["pairs"] == pairs and len(r["run_medians_ms"]) == runs, r
        values = [r["median_ms"], r["mean_ms"], r["p90_ms"], *r["run_medians_ms"]]
        assert all(v > 0 and math.isfinite(v) for v in values), r
        assert min(r["run_medians_ms"]) <= r["median_ms"] <= max(r["run_medians_ms"]) and r["median_ms"] <= r["p90_ms"]
        assert r["ratio"] == pytest.approx(r["median_ms"] / ego[r["size"]], rel=1e-12)
        assert 0 <= r["failures"] <= runs * pairs
    targets = {(t["size"], t["method"], t["what"]): t for t in real["targets"]}
    assert set(targets) == {(s, m, w) for s, m, w, *_ in benchmark.REAL_TARGETS}
    rows = {(r["size"], r["method"]): r for r in real["rows"]}
    for (size, method, what), t in targets.items():
        r = rows[size, method]
        against = None if what == "ms" else rows[size, t["against"]]["median_ms"]
        assert t["measured"] == (r["median_ms"] if against is None else pytest.approx(r["median_ms"] / against))
        assert t["met"] == (t["measured"] <= t["target"] if what == "ms" else t["measured"] >= t["target"])
        # The paper's stages alone are given where the default makes them at the frame's own size:
        # 176x144 (25 344 pixels) but not 640x480, which it halves.
        if what == "ms" and size == "176x144":
            assert t["paper_ms"] == rows[size, "egocomp-seed"]["median_ms"]
        else:
            assert t["paper_ms"] is None


@pytest.mark.slow
def test_quick_has_the_real_rows_on_the_shared_clip_by_default(quick):
    out, _, _ = quick
    doc = json.loads((out / "bench.json").read_text(encoding="utf-8"))
    assert (
        doc["settings"]["real"].endswith("tum_fr1_rpy") and doc["settings"]["real_pairs"] == benchmark.QUICK_REAL_PAIRS
    )
    _real_rows_are_consistent(doc["real"], benchmark.QUICK_REAL_PAIRS, 1)
    md = (out / "bench.md").read_text(encoding="utf-8")
    title = f"### Real clip — ms a pair, 1 thread ('tum_fr1_rpy', 640x480 uint16 range, {benchmark.QUICK_REAL_PAIRS}"
    assert title in md
    for r in doc["real"]["rows"]:
        assert f"| {r['size']} | {r['method']} | 1 | " in md
    assert "- ecc ≥ 6× egocomp's time at 640x480: " in md


@pytest.mark.slow
def test_real_rows_of_a_given_recording_with_runs_and_none_on_request(tmp_path, data_dir):
    base = ["bench", "--quick", "--threads", "1", "--methods", "egocomp", "--data", str(data_dir), "--no-progress"]
    clip = str(data_dir / "tum_fr1_rpy")
    assert main([*base, "--real", clip, "--real-pairs", "2", "--runs", "2", "--out", str(tmp_path / "a")]) == 0
    doc = json.loads((tmp_path / "a" / "bench.json").read_text(encoding="utf-8"))
    assert doc["settings"]["real"] == clip
    _real_rows_are_consistent(doc["real"], 2, 2)
    assert main([*base, "--no-real", "--out", str(tmp_path / "b")]) == 0
    doc = json.loads((tmp_path / "b" / "bench.json").read_text(encoding="utf-8"))
    assert doc["real"] is None and doc["settings"]["real"] is None
    assert "Real clip" not in (tmp_path / "b" / "bench.md").read_text(encoding="utf-8")


@pytest.mark.slow
def test_the_real_rows_without_a_camera_leave_the_odometries_out_and_say_why(tmp_path, data_dir):
    (tmp_path / "clip").mkdir()  # the shared clip's files, but not the shared clip: no camera known
    for name in ("depth", "rgb", "depth.txt", "rgb.txt"):
        (tmp_path / "clip" / name).symlink_to(data_dir / "tum_fr1_rpy" / name)
    settings = benchmark.Settings.quick(
        threads=("1",), methods=("egocomp",), real=str(tmp_path / "clip"), real_pairs=2, data_dir=str(data_dir)
    )
    assert settings.real_camera is None
    bench = benchmark.run(settings, progress=False)
    assert bench.real is not None
    assert [r.method for r in bench.real.rows[:4]] == ["egocomp", "egocomp-image", "egocomp-seed", "ecc"]
    assert set(bench.real.left_out) == {"egocomp-6dof", "egocomp-6dof-image", "odometry-depth", "odometry-rgbd"}
    assert all("intrinsics" in why for why in bench.real.left_out.values())
    assert "- odometry-rgbd did not run: it needs the depth camera's intrinsics" in benchmark.markdown(bench)
    given = dataclasses.replace(settings, real_camera=real.Camera(517.3, 516.5, 318.6, 255.3))
    assert given.real_camera is not None and given.real_camera.fx == 517.3


def test_a_camera_resized_keeps_its_pixel_centres():
    camera = real.Camera(500.0, 400.0, 319.5, 239.5, 1000.0)
    half = benchmark._camera_at(camera, (640, 480), (320, 240))
    assert (half.fx, half.fy, half.cx, half.cy, half.depth_scale) == (250.0, 200.0, 159.5, 119.5, 1000.0)


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("--size", "176by144"),
        ("--size", "4x4"),
        ("--methods", "egocomp,surf"),
        ("--scene", "atlantis"),
        ("--runs", "0"),
        ("--reference-runs", "-1"),
        ("--reference-pairs", "-2"),
        ("--threads", "1,none"),
        ("--threads", "0"),
        ("--frames", "30,1"),
        ("--frames", "3x"),
        ("--real", "/no/such/recording"),
        ("--real-pairs", "-1"),
        ("--real-methods", "egocomp,egocomp-stabilizer"),
        ("--real-methods", "egocomp,surf"),
    ],
)
def test_bad_arguments_are_usage_errors_naming_the_value(option, value, data_dir, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["bench", "--quick", option, value, "--data", str(data_dir), "--out", str(tmp_path)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "egocomp bench: error:" in err
    assert re.search(re.escape(value.split(",")[-1]), err), err
    assert not (tmp_path / "bench.json").exists()


@pytest.mark.parametrize(
    ("changes", "named"),
    [
        ({"methods": ("egocomp", "sift")}, "'sift'"),
        ({"scene": "atlantis"}, "'atlantis'"),
        ({"runs": 0}, "runs"),
        ({"runs": 1.5}, "1.5"),
        ({"threads": ("all", "many")}, "'many'"),
        ({"frames": (1,)}, "frames"),
        ({"sizes": ((4, 4),)}, "4x4"),
        ({"methods": ()}, "methods"),
        ({"real_sizes": (None,)}, "native"),
        ({"real_sizes": ((4, 4),)}, "4x4"),
        ({"real_methods": ()}, "real_methods"),
        ({"real_pairs": -1}, "real_pairs"),
    ],
)
def test_settings_refuse_bad_values_by_name(changes, named, data_dir):
    with pytest.raises(ValueError, match=re.escape(named)):
        benchmark.Settings.quick(data_dir=str(data_dir), **changes)
