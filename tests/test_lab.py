"""The split between the package and its lab: ``import egocomp`` needs none of the ``eval`` extra,
the lab's commands say in one line what is missing (the extra, the shared data), the sample ships in
the package, and one registry names every method for the evaluation and the benchmark."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from egocomp import data, lab
from egocomp.cli import main
from egocomp.lab import baselines, methods

EXTRA = ("cv2", "scipy", "matplotlib", "open3d")
EVALUATE_NEEDS = "egocomp evaluate needs OpenCV, SciPy and matplotlib: pip install 'egocomp[eval]'"
BENCH_NEEDS = "egocomp bench needs OpenCV and SciPy: pip install 'egocomp[eval]'"


def python(code: str, *, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)


def without(modules: tuple[str, ...], command: list[str]) -> subprocess.CompletedProcess:
    """``egocomp <command>`` in a fresh interpreter where ``modules`` cannot be imported."""
    block = "".join(f"sys.modules[{m!r}] = None; " for m in modules)
    return python(f"import sys; {block}from egocomp.cli import main; sys.exit(main({command!r}))")


# --- what imports what -------------------------------------------------------------------------


@pytest.mark.slow
def test_the_package_the_cli_the_data_and_the_registry_import_none_of_the_extra():
    r = python(
        "import sys, egocomp, egocomp.cli, egocomp.data, egocomp.lab, egocomp.lab.methods; "
        f"print(sorted(m for m in {EXTRA!r} if m in sys.modules))"
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


@pytest.mark.slow
def test_the_lab_modules_are_not_public_api():
    import egocomp

    assert not {"evaluation", "benchmark", "baselines", "lab", "data"} & set(egocomp.__all__)
    for old in ("egocomp.evaluation", "egocomp.benchmark", "egocomp.baselines"):
        r = python(f"import {old}")
        assert r.returncode != 0 and "ModuleNotFoundError" in r.stderr, old


@pytest.mark.slow
@pytest.mark.parametrize(
    ("missing", "command", "line"),
    [
        (("cv2",), ["evaluate", "--quick"], EVALUATE_NEEDS),
        (("matplotlib",), ["evaluate"], EVALUATE_NEEDS),
        (EXTRA, ["evaluate", "--data", "/nonexistent"], EVALUATE_NEEDS),
        (("cv2",), ["bench", "--quick"], BENCH_NEEDS),
        (("scipy",), ["bench"], BENCH_NEEDS),
    ],
)
def test_a_lab_command_without_the_extra_says_so_in_one_line(missing, command, line):
    r = without(missing, command)
    assert r.returncode == 2
    assert r.stderr == line + "\n"
    assert r.stdout == ""


def test_a_method_without_its_library_says_so_in_one_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "cv2", None)  # cannot be imported
    with pytest.raises(lab.MissingExtra, match=r"^odometry-rgbd needs OpenCV: pip install 'egocomp\[eval\]'$"):
        lab.load("cv2", "odometry-rgbd")


@pytest.mark.slow
def test_bench_does_not_need_matplotlib_to_start(data_dir, tmp_path):
    r = without(
        ("matplotlib",),
        ["bench", "--quick", "--threads", "1", "--methods", "egocomp", "--no-progress", "--out", str(tmp_path)],
    )
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "bench.json").is_file()


@pytest.mark.slow
def test_demo_runs_without_the_extra():
    r = without(EXTRA, ["demo"])
    assert r.returncode == 0, r.stderr
    assert "mean |error|" in r.stdout


# --- the data ----------------------------------------------------------------------------------


def test_the_sample_ships_in_the_package():
    disparity, image = data.load_sample()
    assert disparity.dtype == np.uint8 and disparity.ndim == 2 and disparity.any()
    assert image.dtype == np.uint8 and image.shape == (*disparity.shape, 3)


def test_data_dir_takes_the_argument_then_the_environment(tmp_path, monkeypatch):
    given, env = tmp_path / "given", tmp_path / "env"
    given.mkdir()
    env.mkdir()
    monkeypatch.setenv(data.DATA_ENV, str(env))
    assert data.data_dir(given) == given and data.data_dir(str(given)) == given
    assert data.data_dir() == env and data.data_dir("") == env
    monkeypatch.delenv(data.DATA_ENV)
    with pytest.raises(FileNotFoundError, match=r"--data DIR.*EGOCOMP_DATA"):
        data.data_dir()
    with pytest.raises(FileNotFoundError, match=r"'.*nowhere' \(given\) is not a directory: .*--data DIR.*EGOCOMP"):
        data.data_dir(tmp_path / "nowhere")
    monkeypatch.setenv(data.DATA_ENV, str(tmp_path / "gone"))
    with pytest.raises(FileNotFoundError, match=r"'.*gone' \(from \$EGOCOMP_DATA\) is not a directory"):
        data.data_dir()


@pytest.mark.parametrize("command", ["evaluate", "bench"])
def test_a_lab_command_without_the_data_says_so_in_one_line(command, tmp_path, monkeypatch, capsys):
    monkeypatch.delenv(data.DATA_ENV)
    assert main([command, "--quick", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"egocomp {command}: ")
    assert "--data DIR" in err and "EGOCOMP_DATA" in err
    # Where the data comes from, so that a user without it can fetch it.
    assert "vision.middlebury.edu" in err and "cvg.cit.tum.de" in err
    assert main([command, "--quick", "--data", str(tmp_path), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"no middlebury/ in the data directory {tmp_path}: " in err
    assert "--data DIR" in err and "EGOCOMP_DATA" in err and "vision.middlebury.edu" in err
    assert not (tmp_path / "table1.json").exists() and not (tmp_path / "bench.json").exists()


# --- the registry ------------------------------------------------------------------------------


def test_the_registry_keeps_every_method_and_each_tools_defaults():
    assert methods.EVALUATION == (
        "egocomp",
        "egocomp-image",
        "egocomp-type1",
        "egocomp-paper",
        "egocomp-seed",
        "egocomp-full-size",
        "egocomp-no-prior",
        "egocomp-no-seed",
        "egocomp-reference",
        *baselines.METHODS,
    )
    assert methods.BENCH == (
        "egocomp",
        "egocomp-image",
        "egocomp-stabilizer",
        "egocomp-sequence",
        "egocomp-sequence-estimate",
        "egocomp-2-python-threads",
        "egocomp-seed",
        "egocomp-reference",
        "sift-disparity",
        "orb",
        "ecc",
        "icp",
    )
    assert set(methods.EVALUATION) | set(methods.BENCH) == set(methods.METHODS)
    assert tuple(n for n, m in methods.METHODS.items() if m.estimator == "baseline") == baselines.METHODS
    assert {n for n, m in methods.METHODS.items() if m.parallel} == {
        "egocomp-sequence",
        "egocomp-sequence-estimate",
        "egocomp-2-python-threads",
    }


def test_names_resolve_with_the_alias_and_refuse_by_name():
    assert methods.resolve(["egocomp-type2", "orb", "egocomp"]) == ("egocomp", "orb")
    assert methods.get("egocomp-type2") is methods.METHODS["egocomp"]
    with pytest.raises(ValueError, match=r"unknown method 'surf'; the methods are egocomp, "):
        methods.resolve(["egocomp", "surf"])
    with pytest.raises(ValueError, match=r"'egocomp-sequence' is not estimated pair by pair"):
        methods.resolve(["egocomp-sequence"], per_pair=True)
    with pytest.raises(ValueError, match="baseline"):
        methods.config("orb")
    assert methods.config("egocomp-paper") == methods.config("egocomp-paper")
    assert methods.config("egocomp").refine and not methods.config("egocomp-seed").refine


def test_evaluate_refuses_a_method_it_cannot_score_in_one_line(data_dir, tmp_path, capsys):
    args = ["evaluate", "--quick", "--methods", "egocomp,egocomp-stabilizer", "--data", str(data_dir)]
    assert main([*args, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'egocomp-stabilizer' is not estimated pair by pair" in err


@pytest.mark.slow
def test_every_method_estimates_a_known_motion_of_the_sample():
    from egocomp import Motion, compensate

    disparity, image = data.load_sample()
    disparity, image = np.ascontiguousarray(disparity[::2, ::2]), np.ascontiguousarray(image[::2, ::2])
    truth = Motion(2.0, 3.0, -2.0, shape=disparity.shape)
    curr_depth = compensate(disparity, truth.inverse(), interpolation="nearest")
    curr_image = compensate(image, truth.inverse())
    for name in methods.METHODS:
        est = methods.estimate(name, disparity, curr_depth, image, curr_image)
        assert est.shape == disparity.shape, name
        if name == "egocomp-paper" or not est.ok:
            continue  # the paper as written may find no object wholly in view
        assert abs(est.tx - truth.tx) < 1.5 and abs(est.ty - truth.ty) < 1.5, (name, est)
