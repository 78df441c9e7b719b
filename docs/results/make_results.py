"""Regenerate the results pages, ``docs/results/*.md``:

    python docs/results/make_results.py                       # every part, a few minutes each
    python docs/results/make_results.py --only accuracy,evaluation
    python docs/results/make_results.py --quick               # a smoke run, into docs/_build/results-quick

The parts, and the command each runs (from the repository's root):

- ``accuracy``: ``python -m egocomp.lab.end_to_end --json FILE`` and the same with ``--no-seed`` and
  ``--paper``, the per-scene accuracy on the shared Middlebury scenes (about 1 min);
- ``evaluation``: ``egocomp evaluate --out DIR``, the paper's Table 1 against the baselines
  (about 2 min); it also refreshes the README's results table;
- ``real``: ``egocomp evaluate --real ../shared/data/tum_fr1_rpy ...``, the shared real clip scored
  by ITF (about 7 min);
- ``confidence``: ``python -m egocomp.lab.confidence --out DIR``, whether ``Motion.confidence``
  ranks the error on the gait sequences and the PSNR gain on the real clip (under 1 min);
- ``stabilize``: ``python -m egocomp.lab.stabilization --repeats 3 --out DIR``, ``egocomp
  stabilize`` in each mode beside vid.stab, VidGear and vidstab on the real clip, each timed as a
  whole run and scored by ``egocomp.quality`` (about 20 min);
- ``batch``: ``python benches/batch_throughput.py --json FILE``, ``egocomp batch``'s recordings a
  minute on 1 and 2 workers against a plain loop (under 1 min);
- ``recognition``: ``egocomp recognize-demo --json FILE --figure PNG`` and ``python
  benches/hmax_speed.py --json FILE``, HMAX's localisation in a walk without and with compensation,
  and its time a frame (about 1 min);
- ``speed``: ``egocomp bench --real ../shared/data/tum_fr1_rpy --out DIR``, the paper's Table 2 and
  the real clip's rows (about 8 min);
- ``criterion``: ``RAYON_NUM_THREADS=1 cargo bench --bench core``, each stage on its own
  (about 5 min).

``speed`` and ``criterion`` share ``speed.md``, each in a section of its own, so either can be
regenerated alone. The commands' own outputs (JSON, logs, figures) go to ``--work`` (``out/results``
by default); ``--reuse`` writes the pages from the outputs already there instead of running the
commands again. Each page says which command produced it, on which machine (CPU model, cores) and
when. Timings are worth something only on a quiet machine: run ``speed`` and ``criterion`` with
nothing else running.

The commands are run as the user would run them, through the ``egocomp`` command line and the JSON
files it writes, never by importing egocomp's evaluation code, so that this script does not depend
on where that code lives in the package.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import re
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
PARTS = ("accuracy", "evaluation", "real", "confidence", "stabilize", "batch", "recognition", "speed", "criterion")

# The paper's Table 1: mean and variance of the absolute errors (rotation °, x px, y px), and its
# Table 2: minimum, maximum and average ms a frame (MATLAB, AMD 2.3 GHz). The evaluation and the
# benchmark print them too; they are the paper's, so they are written down here and not measured.
PAPER_TABLE1 = {
    "proposed": ((0.45, 0.33), (1.18, 0.79), (0.79, 0.59)),
    "SIFT": ((0.83, 0.48), (1.12, 0.37), (1.40, 1.23)),
    "ICP": ((2.14, 1.52), (3.92, 2.73), (6.84, 3.96)),
}

# How the pages name the methods of `egocomp evaluate` and `egocomp bench` (others keep their name).
LABELS = {
    "egocomp": "egocomp (default)",
    "egocomp-image": "egocomp (default) with the image",
    "egocomp-type2": "egocomp (default)",
    "egocomp-seed": "egocomp's paper-derived estimate alone",
    "egocomp-full-size": "egocomp at full size (`max_pixels=0`)",
    "egocomp-no-prior": "egocomp without the prior (`refine_prior=False`)",
    "egocomp-no-seed": "egocomp without the paper's estimate as a start (`refine_seed=False`)",
    "egocomp-6dof": "egocomp 6-DoF (depth)",
    "egocomp-6dof-image": "egocomp 6-DoF with the image",
    "egocomp-6dof-no-lift": "egocomp 6-DoF (depth), no lifted start",
    "egocomp-6dof-no-prior": "egocomp 6-DoF (depth), no prior start",
    "egocomp-6dof-image-photometric": "egocomp 6-DoF with the image, photometric term alone",
    "egocomp-6dof-image-no-lift": "egocomp 6-DoF with the image, no lifted start",
    "odometry-depth": "OpenCV RGB-D odometry, depth only",
    "odometry-rgbd": "OpenCV RGB-D odometry, depth and image",
    "open3d-depth": "Open3D RGB-D odometry, depth only (point to plane)",
    "open3d-rgbd": "Open3D RGB-D odometry, hybrid (depth and image)",
    "egocomp-type1": "egocomp, type-1 sweep",
    "egocomp-paper": "egocomp `paper()`",
    "egocomp-reference": "egocomp.reference (NumPy)",
    "sift-disparity": "SIFT on disparity",
    "sift-gray": "SIFT on gray",
    "orb": "ORB",
    "ecc": "ECC",
    "icp": "ICP",
    "phase-correlation": "phase correlation (no rotation)",
}
# The Criterion benches of benches/core.rs, in the order of the pipeline.
STAGES = (
    "levels",
    "sweep",
    "segmentation",
    "dwt_frame",
    "features",
    "ellipse_fit",
    "estimates_rejection",
    "compensation",
    "estimate",
    "estimate_stream",
    "estimate_stream_compensate",
)
# The `real` group of `cargo bench` (benches/core.rs): its functions and sizes.
REAL_CRITERION = (
    "estimate_compensate",
    "estimate_compensate_image",
    "estimate_compensate_6dof",
    "estimate_compensate_6dof_image",
)
REAL_CRITERION_SIZES = ("640x480", "176x144")
README_BEGIN = "<!-- results table: written by docs/results/make_results.py -->"
README_END = "<!-- end of results table -->"


# --- running the commands ----------------------------------------------------------------------


@dataclass
class Run:
    """What produced a page: the command as a user types it, where, when and how long it took."""

    command: str
    seconds: float
    date: str
    machine: str
    version: str


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8", errors="replace").splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> str:
    system = f"{platform.system()} {platform.machine()}, Python {platform.python_version()}"
    return f"{cpu_model()}, {os.cpu_count()} cores, {system}"


def egocomp_version() -> str:
    """The installed egocomp's version, and the checkout's commit (``+`` when it has local changes)."""
    from importlib import metadata

    version = metadata.version("egocomp")
    git = shutil.which("git")
    if git is None:
        return version
    head = subprocess.run([git, "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    # Local changes, leaving out the pages this script writes itself.
    dirty = subprocess.run(
        [
            git,
            "status",
            "--porcelain",
            "--untracked-files=no",
            "--",
            ".",
            ":!docs/results/*.md",
            ":!docs/results/figures",
            ":!README.md",
        ],
        cwd=ROOT,
        capture_output=True,
    )
    if head.returncode:
        return version
    return f"{version}, commit {head.stdout.strip()}{'+' if dirty.stdout.strip() else ''}"


def egocomp_command() -> list[str]:
    beside = Path(sys.executable).with_name("egocomp")
    found = str(beside) if beside.exists() else shutil.which("egocomp")
    if found is None:
        sys.exit("the egocomp command is not installed: pip install '.[eval]' first")
    return [found]


def run(argv: list[str], shown: str, log: Path, env: dict[str, str] | None = None) -> Run:
    """Run ``argv`` from the repository's root, its output to ``log``; stop with its tail if it fails."""
    log.parent.mkdir(parents=True, exist_ok=True)
    print(f"$ {shown}", flush=True)
    start = time.perf_counter()
    with open(log, "w", encoding="utf-8") as f:
        done = subprocess.run(argv, cwd=ROOT, stdout=f, stderr=subprocess.STDOUT, env={**os.environ, **(env or {})})
    seconds = time.perf_counter() - start
    if done.returncode:
        tail = "".join(log.read_text(encoding="utf-8", errors="replace").splitlines(keepends=True)[-30:])
        sys.exit(f"{shown} failed ({done.returncode}); the end of {log}:\n{tail}")
    print(f"  done in {seconds:.0f} s", flush=True)
    return Run(shown, seconds, today(), machine(), egocomp_version())


def today() -> str:
    return datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


def save_run(path: Path, runs: list[Run]) -> None:
    path.write_text(json.dumps([r.__dict__ for r in runs], indent=1) + "\n", encoding="utf-8")


def load_run(path: Path) -> list[Run]:
    if not path.exists():
        sys.exit(f"--reuse: {path} is missing; run this part without --reuse first")
    return [Run(**r) for r in json.loads(path.read_text(encoding="utf-8"))]


# --- page text ---------------------------------------------------------------------------------


def provenance(runs: list[Run], *, regenerate: str, quick: bool) -> list[str]:
    """The lines that say what produced a page: commands, machine, date, version."""
    first = runs[0]
    lines = []
    if quick:
        lines += [
            "```{warning}",
            "A quick smoke run of the generator (`--quick`), made to check it works: these figures are not results.",
            "```",
            "",
        ]
    commands = "; ".join(f"`{r.command}` ({duration(r.seconds)})" for r in runs)
    lines += [
        f"Produced by {commands} on {first.machine}, {first.date}, egocomp {first.version}. "
        f"Regenerate with `{regenerate}`.",
        "",
    ]
    return lines


def duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 90 else f"{int(seconds // 60)} min {round(seconds % 60)} s"


def table(head: list[str], rows: list[list[str]], align: list[str] | None = None) -> list[str]:
    rule = align or ["---"] * len(head)
    return [
        "| " + " | ".join(head) + " |",
        "| " + " | ".join(rule) + " |",
        *("| " + " | ".join(r) + " |" for r in rows),
    ]


def f3(v: float | None) -> str:
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.3f}"


def f2(v: float | None) -> str:
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.2f}"


def label(method: str) -> str:
    return LABELS.get(method, method)


def write(path: Path, lines: list[str]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    text = "\n".join(lines).rstrip() + "\n"
    path.write_text(text, encoding="utf-8")
    print(f"  wrote {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}")


# --- accuracy ----------------------------------------------------------------------------------


def accuracy(work: Path, out: Path, *, quick: bool, reuse: bool) -> None:
    pairs = ["--pairs", "2"] if quick else []
    configs = {"default": [], "no-seed": ["--no-seed"], "paper": ["--paper"]}
    files = {name: work / f"accuracy-{name}.json" for name in configs}
    if reuse:
        runs = load_run(work / "accuracy-run.json")
    else:
        runs = []
        for name, path in files.items():
            flag = configs[name]
            shown = " ".join(["python -m egocomp.lab.end_to_end", *flag, *pairs])
            argv = [sys.executable, "-m", "egocomp.lab.end_to_end", *flag, *pairs, "--json", str(path)]
            runs.append(run(argv, shown, work / f"accuracy-{name}.log"))
        save_run(work / "accuracy-run.json", runs)
    docs = {name: json.loads(path.read_text(encoding="utf-8")) for name, path in files.items()}
    default, no_seed, paper = docs["default"], docs["no-seed"], docs["paper"]
    n = default["pairs_per_scene"]

    def cells(scene: dict) -> list[str]:
        return [*map(f3, scene["mean"] or [None] * 3), str(n - scene["estimated"])]

    rows = []
    for d, s, p in zip(default["scenes"], no_seed["scenes"], paper["scenes"]):
        rows.append([d["scene"], *cells(d), *cells(s), *cells(p)])
    da, sa, pa = default["all"], no_seed["all"], paper["all"]
    rows.append(
        [
            "**all estimated pairs**",
            *(f"**{f3(v)}**" for v in da["mean"] or [None] * 3),
            f"{da['estimated']} estimated",
            *map(f3, sa["mean"] or [None] * 3),
            f"{sa['estimated']} estimated",
            *map(f3, pa["mean"] or [None] * 3),
            f"{pa['estimated']} estimated",
        ]
    )
    t1 = default["paper_table_1"]
    rows.append(["*the paper's Table 1*", *(f"*{v}*" for v in t1), *[""] * 9])

    def reasons(doc: dict, config: str) -> list[str]:
        where: dict[str, list[str]] = {}
        for scene in doc["scenes"]:
            for reason, count in scene["failures"].items():
                where.setdefault(reason, []).append(f"{scene['scene']} {count}")
        return [f'- {config}: "{reason}" ({", ".join(scenes)})' for reason, scenes in where.items()]

    by_config = [*reasons(default, "default"), *reasons(no_seed, "no seed"), *reasons(paper, "`paper()`")]
    lines = [
        "# Accuracy on the shared scenes",
        "",
        *provenance(runs, regenerate="python docs/results/make_results.py --only accuracy", quick=quick),
        "Each of the 15 shared Middlebury ground-truth disparities is warped with "
        "`cv2.warpAffine(d, M, flags=INTER_NEAREST, borderValue=0)` by a random rotation of −10…10° and a "
        f"random translation of −15…15 px, {n} pairs a scene (seeded), and the motion is estimated back "
        "from the two depth frames. The figures are the mean absolute errors of the pairs that were "
        'estimated; a pair that was not counts under "not est.". Accuracy does not depend on the machine.',
        "",
        *table(
            [
                "scene",
                "default: rot °",
                "x px",
                "y px",
                "not est.",
                "no seed: rot °",
                "x px",
                "y px",
                "not est.",
                "`paper()`: rot °",
                "x px",
                "y px",
                "not est.",
            ],
            rows,
            ["---", *["--:"] * 12],
        ),
        "",
        'The default is `EstimatorConfig()`; "no seed" is `EstimatorConfig(refine_seed=False)`, the default '
        "without the paper's estimate as a start of the alignment (these pairs are independent, so no "
        "stream prior either: the alignment starts from the identity and the profile shifts alone); "
        "`paper()` is `EstimatorConfig.paper()`, the paper as written. Why pairs were not estimated, and where:",
        "",
        *(by_config or ["- every pair was estimated"]),
        "",
        "A scene whose pairs are all not estimated is a slanted plane or a cluttered surface: the sweep "
        "finds only a few thresholds there, every band then reaches the frame's edge, and egocomp reports "
        "that it has nothing to track rather than guess. `tests/test_end_to_end.py` pins these figures "
        "against the paper's Table 1.",
    ]
    write(out / "accuracy.md", lines)


# --- evaluation --------------------------------------------------------------------------------


def evaluation(work: Path, out: Path, *, quick: bool, reuse: bool, readme: bool) -> None:
    dest = work / "evaluation"
    if reuse:
        runs = load_run(work / "evaluation-run.json")
    else:
        flags = ["--quick"] if quick else []
        shown = " ".join(["egocomp evaluate", *flags, "--out", "DIR"])
        argv = [*egocomp_command(), "evaluate", *flags, "--out", str(dest), "--no-progress"]
        runs = [run(argv, shown, work / "evaluation.log")]
        save_run(work / "evaluation-run.json", runs)
    doc = json.loads((dest / "table1.json").read_text(encoding="utf-8"))
    rows = doc["rows"]
    groups = list(dict.fromkeys((r["size"], r["kind"]) for r in rows))
    sizes = list(dict.fromkeys(size for size, _ in groups))

    def stat(r: dict, v: str) -> str:
        return f"{f2(r[v]['mean'])}/{f2(r[v]['variance'])}"

    def overall(size: str, kind: str, motion_kind: str) -> list[str]:
        sel = [
            r for r in rows if (r["size"], r["kind"], r["motion_kind"], r["scene"]) == (size, kind, motion_kind, "all")
        ]
        body = [
            [
                label(r["method"]),
                stat(r, "rotation_deg"),
                stat(r, "x_px"),
                stat(r, "y_px"),
                str(r["pairs"]),
                str(r["failures"]),
                f"{r['ms']:.1f}",
            ]
            for r in sel
        ]
        if motion_kind == "inter":
            body += [
                [f"*paper: {name}*", *(f"*{m:.2f}/{v:.2f}*" for m, v in stats), "", "", ""]
                for name, stats in PAPER_TABLE1.items()
            ]
        return table(
            ["method", "rot °", "x px", "y px", "pairs", "failures", "ms/pair"],
            body,
            ["---", "--:", "--:", "--:", "--:", "--:", "--:"],
        )

    def per_scene(size: str, kind: str) -> list[str]:
        sel = [
            r for r in rows if (r["size"], r["kind"], r["motion_kind"]) == (size, kind, "inter") and r["scene"] != "all"
        ]
        order = {name: i for i, name in enumerate(dict.fromkeys(r["scene"] for r in sel))}
        sel.sort(key=lambda r: order[r["scene"]])  # stable: methods keep their order within a scene
        body = [
            [
                r["scene"],
                label(r["method"]),
                f2(r["rotation_deg"]["mean"]),
                f2(r["x_px"]["mean"]),
                f2(r["y_px"]["mean"]),
                str(r["failures"]),
            ]
            for r in sel
        ]
        return table(
            ["scene", "method", "rot °", "x px", "y px", "failures"], body, ["---", "---", "--:", "--:", "--:", "--:"]
        )

    figures = out / "figures"
    shown_figures = []
    for png in sorted(dest.glob("fig*.png")):
        figures.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(png, figures / png.name)
        shown_figures.append(png.name)

    lines = [
        "# Evaluation against baselines",
        "",
        *provenance(runs, regenerate="python docs/results/make_results.py --only evaluation", quick=quick),
        "The paper's Table 1 and Figs. 5 and 8, on ground-truth sequences of the shared scenes. "
        '`pip install ".[eval]"` installs the tools; `egocomp evaluate --out DIR` writes `table1.md`, '
        "`table1.csv` and `table1.json` (per scene and overall, every estimate and every failure's reason) "
        "and the figures.",
        "",
        f"- **The sequences.** Each scene gets a gait cycle of {doc['frames']} frames: sway 8 px and roll 3° at the "
        "step rate, bob 4 px at twice it. The depth is warped nearest-neighbour (out of view = 0) and the "
        "image bilinearly, at each size below (176×144 is the paper's SR4000).",
        "- **The methods.** The egocomp variants and the NumPy reference run on identical frames with "
        "OpenCV's SIFT on the disparity and on the gray image, ORB, ECC, 2-D point-to-point ICP on depth "
        "edges, and phase correlation. The feature methods use a seeded rigid 2-point RANSAC and a Kabsch "
        "fit, because `cv2.estimateAffinePartial2D` also fits scale.",
        "- **The figures.** Mean/variance of the absolute error, over the pairs that were estimated; a "
        'failed pair (an exception or `ok=False`) is counted under "failures" and not averaged. The ms '
        "are the estimate alone, each method single-threaded, so they compare within the run.",
        *(f"- {note}" for note in doc["notes"]),
        "",
    ]
    for size, kind in groups:
        for motion_kind, title in (("inter", "inter-frame motion"), ("to-first", "motion to the first frame")):
            lines += [f"## {size}, {kind} sequences: {title}", "", *overall(size, kind, motion_kind), ""]
    if shown_figures:
        lines += ["## Figures", ""]
        for name in shown_figures:
            lines += [f"![{name}](figures/{name})", ""]
    lines += ["## Per scene", ""]
    for size, kind in groups:
        lines += [f"### {size}, {kind} sequences: inter-frame motion", "", *per_scene(size, kind), ""]
    write(out / "evaluation.md", lines)
    if readme and not quick:
        readme_table(rows, sizes, groups, doc["notes"])


def readme_table(rows: list[dict], sizes: list[str], groups: list[tuple[str, str]], notes: list[str]) -> None:
    """The README's one results table: inter-frame accuracy, every method, over all scenes."""
    kind = groups[0][1]
    by = {
        (r["method"], r["size"]): r for r in rows if (r["kind"], r["motion_kind"], r["scene"]) == (kind, "inter", "all")
    }
    methods = list(dict.fromkeys(m for m, _ in by))
    head = ["method"] + [
        f"{size}: {v}" if i == 0 else v for size in sizes for i, v in enumerate(("rot °", "x px", "y px", "fail"))
    ]
    body = []
    for m in methods:
        cells = [label(m)]
        for size in sizes:
            r = by.get((m, size))
            cells += (
                [f2(r[v]["mean"]) for v in ("rotation_deg", "x_px", "y_px")] + [str(r["failures"])] if r else ["–"] * 4
            )
        body.append(cells)
    for name, stats in PAPER_TABLE1.items():
        body.append([f"*paper: {name}*", *(f"*{m:.2f}*" for m, _ in stats), "", *[""] * 4 * (len(sizes) - 1)])
    pairs = {size: by[(methods[0], size)]["pairs"] + by[(methods[0], size)]["failures"] for size in sizes}
    text = [
        README_BEGIN,
        *table(head, body, ["---"] + ["--:"] * 4 * len(sizes)),
        "",
        f"Mean absolute error of the inter-frame motion over {', '.join(f'{pairs[s]} pairs at {s}' for s in sizes)} "
        f'({kind} sequences of the 15 shared Middlebury scenes); "fail" counts the pairs not estimated, which are '
        "not averaged. The paper's rows are its Table 1 (SR4000 data).",
        *notes,
        README_END,
    ]
    path = ROOT / "README.md"
    old = path.read_text(encoding="utf-8")
    if README_BEGIN not in old or README_END not in old:
        print(f"  README.md has no {README_BEGIN!r} … {README_END!r} block: left as it is")
        return
    start, end = old.index(README_BEGIN), old.index(README_END) + len(README_END)
    path.write_text(old[:start] + "\n".join(text) + old[end:], encoding="utf-8")
    print("  wrote README.md's results table")


# --- speed -------------------------------------------------------------------------------------


def set_section(path: Path, part: str, lines: list[str], header: list[str]) -> None:
    """Replace ``part``'s section of a page shared by two parts, keeping the other's."""
    begin, end = f"<!-- section {part} -->", f"<!-- end of section {part} -->"
    old = path.read_text(encoding="utf-8") if path.exists() else ""
    sections = {}
    for name in ("speed", "criterion"):
        b, e = f"<!-- section {name} -->", f"<!-- end of section {name} -->"
        if b in old and e in old:
            sections[name] = old[old.index(b) : old.index(e) + len(e)]
    sections[part] = "\n".join([begin, *lines, end])
    placeholder = {
        "speed": "<!-- section speed -->\n## Table 2: time a frame\n\nTo be regenerated: "
        "`python docs/results/make_results.py --only speed` on a quiet machine.\n<!-- end of section speed -->",
        "criterion": "<!-- section criterion -->\n## Each stage\n\nTo be regenerated: "
        "`python docs/results/make_results.py --only criterion` on a quiet machine.\n<!-- end of section criterion -->",
    }
    body = [
        *header,
        sections.get("speed", placeholder["speed"]),
        "",
        sections.get("criterion", placeholder["criterion"]),
    ]
    write(path, body)


SPEED_HEADER = [
    "# Speed",
    "",
    "Two suites, each in its section below with the command, the machine and the date that produced it. "
    "Timings depend on the machine and on what else runs on it, so both are taken with nothing else running.",
    "",
    "- `egocomp bench --real ../shared/data/tum_fr1_rpy --out DIR`: the paper's Table 2, the time a frame of "
    "estimating and compensating a gait sequence, for egocomp and the baselines, on one thread and on all; and "
    "the same on the real clip's uint16 range frames, against ECC, on one thread.",
    "- `RAYON_NUM_THREADS=1 cargo bench --bench core` (Criterion, `benches/core.rs`): every stage and the "
    "whole estimate on their own, at three sizes. `make test` runs each bench once as a smoke test.",
    "",
]


STABILIZE_REPEATS = 3  # timed runs of every method; the page gives the median


def stabilize(work: Path, out: Path, *, quick: bool, reuse: bool) -> None:
    """egocomp stabilize beside vid.stab, VidGear and vidstab on the real clip, scored by egocomp.quality."""
    dest = work / "stabilization"
    if reuse:
        runs = load_run(work / "stabilize-run.json")
    else:
        flags = ["--quick"] if quick else ["--repeats", str(STABILIZE_REPEATS)]
        flags += ["--intrinsics", "tum-fr1"]  # the clip's camera: the rotation model's rows too
        shown = " ".join(["python -m egocomp.lab.stabilization", *flags, "--out", "DIR"])
        argv = [sys.executable, "-m", "egocomp.lab.stabilization", *flags, "--out", str(dest)]
        runs = [run(argv, shown, work / "stabilization.log")]
        save_run(work / "stabilize-run.json", runs)
    doc = json.loads((dest / "stabilization.json").read_text(encoding="utf-8"))
    frames, repeats = doc["frames"], doc["repeats"]
    metrics = (("ss", f3), ("ssd", f3), ("shake_px", f2), ("shake_deg", f2))
    cover = (("cropping_ratio", f3), ("distortion", f3), ("uncovered", f3), ("itf", f2))
    body, notes = [], []
    for r in doc["rows"]:
        q = r["quality"] or {}
        ms = r["ms_per_frame"]
        cells = [fmt(q.get(key)) for key, fmt in (*metrics, *cover)]
        body.append([r["method"], *cells, "–" if ms is None else f"{ms:.1f}"])
        if r["error"] is not None:
            notes.append(f"- **{r['method']}** failed: {r['error']}")
        elif r["frames_out"] != r["frames_in"]:
            notes.append(
                f"- **{r['method']}** gives {r['frames_out']} of the {r['frames_in']} frames (its output frame 0 is "
                f"input frame {r['first']}), scored against the input frames they show."
            )
        if r["note"] is not None:
            notes.append(f"- **{r['method']}**: {r['note']}.")
    settings = [f"- **{r['method']}**: `{r['settings']}`" for r in doc["rows"] if r["kind"] != "raw"]
    shared = [r for r in doc["rows"] if r.get("shared") is not None]
    same_frames = []
    if shared:
        fewest = min(shared, key=lambda r: r["frames_out"])
        same_frames = [
            "## On the same frames",
            "",
            f"A method that gives fewer frames is scored above on those it gives. Here every output is scored on the "
            f"input frames all of them show, {shared[0]['shared']['frames']} from input frame {fewest['first']}: the "
            f"stretch {fewest['method']} covers. A score over another stretch of the path differs (its low band is "
            "the path's first five components over that stretch), so compare within a table.",
            "",
            *table(
                ["method", "SS", "SSd", "shake px", "shake °", "CR", "distortion", "uncovered", "ITF"],
                [[r["method"], *[fmt(r["shared"].get(key)) for key, fmt in (*metrics, *cover)]] for r in shared],
                ["---", *["--:"] * 8],
            ),
            "",
        ]
    windowed = [r for r in doc["rows"] if r.get("windows") is not None]
    if windowed:
        frames_a_window = windowed[0]["windows"]["frames"]
        same_frames += [
            "## Over windows of two seconds",
            "",
            f"The residual shake of a whole stretch is its path above that stretch's low band: periods under a sixth "
            f"of its length, so a score rests on one stretch's spectrum, and on a long video takes in slow, intended "
            f"motion. `egocomp.quality.windowed_shake` averages it over every window of {frames_a_window} "
            f"consecutive frames ({doc['window_seconds']:g} s) of the frames above, where the band is the same "
            "whatever the length.",
            "",
            *table(
                ["method", "shake px", "shake °"],
                [[r["method"], f2(r["windows"]["shake_px"]), f2(r["windows"]["shake_deg"])] for r in windowed],
                ["---", "--:", "--:"],
            ),
            "",
        ]
    encoded = [r for r in doc["rows"] if r.get("encodings") is not None]
    if encoded:
        from egocomp.lab.stabilization import spread

        count = len(encoded[0]["encodings"]["shake_px"])

        same_frames += [
            "## How far the measurement moves",
            "",
            f"The frames scored above of {len(encoded)} rows, encoded {count} times more as the outputs are, each time "
            f"after {doc['encoding_pixels']} of a frame's values are moved by one level (out of 921 600 at 640×480; no "
            "one can see it): the residual shake of each encoding, its mean and "
            "its lowest and highest. The encoding carries the change into every block of the frame, and the SIFT "
            "tracker's RANSAC fit into its path: a difference between two rows smaller than their spread here is the "
            "measurement's, not the stabilisers'.",
            "",
            *table(
                ["method", "shake px", "shake °"],
                [
                    [r["method"], spread(r["encodings"]["shake_px"]), spread(r["encodings"]["shake_deg"])]
                    for r in encoded
                ],
                ["---", "--:", "--:"],
            ),
            "",
        ]
    versions = ", ".join(f"{name} {version or 'not installed'}" for name, version in doc["versions"].items())
    lines = [
        "# Stabilising recordings: egocomp beside its peers",
        "",
        *provenance(runs, regenerate="python docs/results/make_results.py --only stabilize", quick=quick),
        f"The shared real clip, TUM RGB-D `freiburg1_rpy`'s first {frames} frames ({doc['size']}, "
        f"{doc['fps']:.0f} fps): a hand-held Kinect turned about all three axes on purpose. `egocomp stabilize` "
        f"runs in {sum(r['kind'] == 'egocomp' for r in doc['rows'])} ways and the peers (vid.stab, VidGear, vidstab) "
        f"in {sum(r['kind'] == 'peer' for r in doc['rows'])}, on the same frames; every output is "
        "scored by `egocomp.quality` against the unstabilised frames, with the SIFT tracker, as the field scores "
        "stabilisers. [Scoring a stabilised video](../quality.md) defines each metric:",
        "",
        "- **SS**, the stability score (Liu et al. 2013): the share of the output's camera path's spectral energy "
        "in its lowest frequencies, 0–1, higher is steadier; the lower of the translation's and the rotation's.",
        "- **SSd**: the same score once the line from each path's first sample to its last is taken out, so that a "
        "path that ends away from where it began scores by its shake and not by that drift.",
        "- **shake px** and **shake °**: what is left of the shake: the path the frame's centre takes, detrended, "
        "its RMS at periods under a sixth of the stretch, in pixels (the centre's translation) and degrees (the "
        "turn of the image's rows about it); lower is steadier.",
        "- **CR**, the cropping ratio: how much each output frame zooms into its input frame, 1 / scale, "
        "averaged; 1 is no zoom.",
        "- **distortion**: the worst frame's ratio of the two eigenvalues of that input-to-output map's linear "
        "part; 1 is a similarity, lower is a shear or a stretch.",
        "- **uncovered**: the mean share of an output frame that no input pixel covers, the border a warp shows.",
        "- **ITF**, the inter-frame transformation fidelity: the mean PSNR of consecutive output frames over the "
        "area both show, dB; higher is steadier.",
        f"- **ms a frame**: the wall time of the whole run (the process's start, reading the input, every pass and "
        f"the encoding) over the {frames} input frames, the median of {repeats} run{'s' * (repeats != 1)}. The "
        "methods' runs take turns, so a shared machine's load falls on each alike: compare the ratios. egocomp runs "
        "quiet (`-q`) with no `--summary`, so, as no peer does, it does not score its own output as it writes it.",
        "",
        "## Side by side",
        "",
        *table(
            ["method", "SS", "SSd", "shake px", "shake °", "CR", "distortion", "uncovered", "ITF", "ms a frame"],
            body,
            ["---", *["--:"] * 9],
        ),
        "",
        *notes,
        *([""] if notes else []),
        *same_frames,
        "## How each one ran",
        "",
        f"- **The input.** The clip's colour frames as one video, {doc['raw_video']}, which every peer reads and "
        "every output is scored against; egocomp reads the recording itself (its depth and colour PNGs). The raw "
        "row scores that video as it is.",
        f"- **The {sum(r['kind'] == 'measurement' for r in doc['rows'])} rows after it** are that video changed "
        "only as the outputs' scoring sees them: encoded as the outputs are, and zoomed about "
        "its centre by the default crop's zoom (one fixed map for every frame, which adds no motion). None is "
        "steadier or shakier than the raw video, so what they score beyond the raw row is the measurement's own "
        "doing (the encoding's noise, and the zoom's magnification of what the tracker reads), the size of a "
        "difference between two methods that it cannot tell from noise.",
        *(
            [
                f"- **The {truth} rows of the ground truth's motions** are that video stabilised by egocomp's own "
                "path, fed not its estimates but each pair's true in-plane motion at the images' instants (from the "
                "clip's motion-capture poses, as [the ground-truth page](groundtruth.md) defines it), and rendered as "
                "egocomp renders: what the path under its crop window and the measurement leave when the estimates "
                "have no error. They are rendered in the lab's process, so they have no time."
            ]
            if (truth := sum(r["kind"] == "truth" for r in doc["rows"]))
            else []
        ),
        f"- **The outputs** are {doc['output_video']}, as egocomp's writer encodes them, for egocomp, vid.stab and "
        "VidGear; vidstab writes its own default, MJPG.",
        *settings,
        "- vid.stab's passes get the frames as yuv420p (it works on planar YUV). VidGear's `crop_n_zoom` crops only "
        "with a `border_size`, so it takes the value of VidGear's own examples; VidGear returns nothing while its "
        "window fills (its first frame is lost), and from 0.3.9 its `flush()` gives the rest at the end. vidstab "
        "predates OpenCV 5 and its headless builds: `egocomp.lab.peers.opencv5_for_vidstab` lets it run on them "
        "without changing what it computes.",
        f"- **Versions**: {versions}.",
    ]
    write(out / "stabilize.md", lines)


def batch(work: Path, out: Path, *, quick: bool, reuse: bool) -> None:
    """``egocomp batch``'s throughput on a LocalCluster (``benches/batch_throughput.py``)."""
    dest = work / "batch.json"
    if reuse:
        runs = load_run(work / "batch-run.json")
    else:
        flags = ["--recordings", "2", "--frames", "10"] if quick else []
        shown = " ".join(["python benches/batch_throughput.py", *flags, "--json", "FILE"])
        argv = [sys.executable, str(ROOT / "benches" / "batch_throughput.py"), *flags, "--json", str(dest)]
        runs = [run(argv, shown, work / "batch.log")]
        save_run(work / "batch-run.json", runs)
    doc = json.loads(dest.read_text(encoding="utf-8"))
    n = doc["recordings"]
    speedup = doc["workers"]["2"]["per_minute"] / doc["workers"]["1"]["per_minute"]
    body = [["plain loop, one process", f"{doc['plain_seconds']:.2f}", f"{doc['plain_per_minute']:.0f}", "–"]]
    for workers, r in doc["workers"].items():
        body.append(
            [
                f"egocomp batch, {workers} worker{'s' * (workers != '1')}",
                f"{r['seconds']:.2f}",
                f"{r['per_minute']:.0f}",
                f"{r['startup_s']:.2f}",
            ]
        )
    lines = [
        "# Many recordings at once",
        "",
        *provenance(runs, regenerate="python docs/results/make_results.py --only batch", quick=quick),
        f"`egocomp batch` on {n} recordings: walking-gait sequences of {doc['frames']} frames of the first {n} "
        "shared Middlebury scenes at their own size, as `.npz` stacks, each stabilised in the default mode with "
        "its motion CSV and summary written. The plain loop runs `egocomp.pipeline.stabilize` on each in turn in "
        "one process; both it and each worker run the Rust core on one thread (`RAYON_NUM_THREADS=1`), so "
        "one worker does the loop's work plus the batch's. The cluster's start-up, and its workers' import of "
        "egocomp, are timed apart.",
        "",
        *table(
            ["run", "seconds", "recordings a minute", "cluster start-up s"],
            body,
            ["---", "--:", "--:", "--:"],
        ),
        "",
        f"Against the loop, one worker costs {doc['overhead_ms_per_recording']:.0f} ms a recording (scheduling, "
        f"the input's fingerprint, the summary and the rename of its folder). Two workers on the machine's "
        f"{doc['machine'].split(', ')[-1]} take {speedup:.2f}× "
        "the recordings a minute of one: the scheduler, the client and each recording's read-ahead thread share "
        "those cores.",
    ]
    write(out / "batch.md", lines)


def recognition(work: Path, out: Path, *, quick: bool, reuse: bool) -> None:
    """HMAX's localisation in a walk, raw and compensated (``egocomp recognize-demo``), and its speed."""
    demo_json, speed_json = work / "recognition.json", work / "hmax_speed.json"
    picture = out / "figures" / "recognition_boxes.png"
    if reuse:
        runs = load_run(work / "recognition-run.json")
    else:
        frames = ["--frames", "6"] if quick else []
        shown = " ".join(["egocomp recognize-demo", *frames, "--json FILE --figure PNG"])
        argv = [*egocomp_command(), "recognize-demo", *frames, "--json", str(demo_json), "--figure", str(picture)]
        runs = [run(argv, shown, work / "recognition.log")]
        flags = ["--runs", "1"] if quick else []
        shown = " ".join(["python benches/hmax_speed.py", *flags, "--json FILE"])
        argv = [sys.executable, str(ROOT / "benches" / "hmax_speed.py"), *flags, "--json", str(speed_json)]
        runs.append(run(argv, shown, work / "hmax_speed.log"))
        save_run(work / "recognition-run.json", runs)
    doc = json.loads(demo_json.read_text(encoding="utf-8"))
    speed_doc = json.loads(speed_json.read_text(encoding="utf-8"))
    body = [
        [
            "jitter of the top box's centre, px",
            f"{doc['jitter_px']['raw']:.1f}",
            f"{doc['jitter_px']['compensated']:.1f}",
        ],
        [
            "hit rate, reference frame (IoU ≥ 0.5)",
            f"{doc['hit_rate']['raw']:.0%}",
            f"{doc['hit_rate']['compensated']:.0%}",
        ],
        [
            "hit rate, each frame's own coordinates",
            f"{doc['hit_rate_own_frame']['raw']:.0%}",
            f"{doc['hit_rate_own_frame']['compensated']:.0%}",
        ],
    ]
    ms = doc["ms_per_frame"]
    speed_rows = [[r["size"], r["call"], f"{r['ms']:.0f}"] for r in speed_doc["rows"]]
    lines = [
        "# Object recognition after compensation",
        "",
        *provenance(runs, regenerate="python docs/results/make_results.py --only recognition", quick=quick),
        f"The paper's section 3.4 as an experiment (`egocomp recognize-demo`): an HMAX detector (Serre et al.'s "
        "first four bands, 120 S2 prototypes, a linear SVM on the C2 features) is trained on the embedded sample "
        "scene alone, on jittered crops of its paint cup against patches of the rest. It then looks for the cup "
        f"in each of {doc['frames']} frames of a walk of the scene (sway 24 px, bob 12 px, roll 5°), raw and "
        "compensated by a locked `egocomp.Stabilizer` from the depth and the image. A hit is a top box that "
        "overlaps the cup's true box by an intersection over union of 0.5 or more: in the reference frame "
        "(where a robot that does not compensate would look for it), or in each frame's own coordinates (the "
        "true box carried by the head's motion), which shows the roll's effect on HMAX itself apart from the "
        "shift. The jitter is the median distance of the top box's centre from its median over the frames.",
        "",
        *table(["", "raw", "compensated"], body, ["---", "--:", "--:"]),
        "",
        f"Recognition took {ms['recognition']:.0f} ms a frame (the S2 maps of the 463×370 frame, and the windows' "
        f"SVM scores) and compensation {ms['compensation']:.1f} ms.",
        "",
        "![HMAX's three strongest boxes on four frames, raw and compensated](figures/recognition_boxes.png)",
        "",
        "## HMAX's time a frame",
        "",
        f"`python benches/hmax_speed.py`: {speed_doc['prototypes']} prototypes, one OpenCV thread, median of "
        f"{speed_doc['runs']} calls; the C2 features (classification) and the S2 maps (localisation).",
        "",
        *table(["frame", "call", "ms"], speed_rows, ["---", "---", "--:"]),
    ]
    write(out / "recognition.md", lines)


def speed(work: Path, out: Path, *, quick: bool, reuse: bool) -> None:
    from egocomp.data import data_dir

    dest = work / "bench"
    if reuse:
        runs = load_run(work / "speed-run.json")
    else:
        flags = ["--quick"] if quick else []
        recording = data_dir() / "tum_fr1_rpy"  # named, so that a missing clip fails rather than drops the rows
        shown = " ".join(["egocomp bench --real ../shared/data/tum_fr1_rpy", *flags, "--out", "DIR"])
        argv = [*egocomp_command(), "bench", "--real", str(recording), *flags, "--out", str(dest), "--no-progress"]
        runs = [run(argv, shown, work / "speed.log")]
        save_run(work / "speed-run.json", runs)
    doc = json.loads((dest / "bench.json").read_text(encoding="utf-8"))
    s = doc["settings"]
    mc = doc["machine"]
    runs = [Run(r.command, r.seconds, r.date, f"{mc['cpu']}, {mc['cores']} cores", r.version) for r in runs]
    rows = doc["rows"]
    threads = list(dict.fromkeys((r["threads"], r["n_threads"]) for r in rows))

    def ms(v: float) -> str:
        return f"{v:.3f}" if v < 1 else f"{v:.2f}" if v < 10 else f"{v:.1f}" if v < 1000 else f"{v:.0f}"

    def setting(t: str, n: int) -> str:
        return f"all cores ({n})" if t == "all" else f"{n} thread{'s' * (n != 1)}"

    lines = [
        "## Table 2: time a frame",
        "",
        *provenance(runs, regenerate="python docs/results/make_results.py --only speed", quick=quick),
        f"The '{s['scene']}' scene, gait sequences of {' and '.join(map(str, s['frames']))} frames, "
        f"{s['runs']} run{'s' * (s['runs'] != 1)} each; every method interleaved within a run, and each thread "
        "setting in a process of "
        "its own. A frame is the estimate of its motion from the frame before plus the compensation of its gray "
        "image; min, max, average and median are over the mean ms a frame of each (sequence, run).",
        "",
    ]
    for size in dict.fromkeys(r["size"] for r in rows):
        by = {(r["threads"], r["method"]): r for r in rows if r["size"] == size}
        methods = list(dict.fromkeys(m for _, m in by))
        first_t = threads[0][0]
        head = ["method", f"{setting(*threads[0])}: min", "max", "average", "median", "× egocomp"]
        for t, n in threads[1:]:
            head += [f"{setting(t, n)}: median", "× egocomp"]
        head.append("failures")
        body = []
        for m in methods:
            r = by[(first_t, m)]
            ratio = lambda x: "–" if x["ratio"] is None else f"{x['ratio']:.2f}"  # noqa: E731
            cells = [
                f"**{m}**" if m == "egocomp" else m,
                ms(r["min_ms"]),
                ms(r["max_ms"]),
                ms(r["average_ms"]),
                ms(r["median_ms"]),
                ratio(r),
            ]
            failures, pairs = r["failures"], r["pairs"]
            for t, _ in threads[1:]:
                x = by.get((t, m))
                cells += [ms(x["median_ms"]), ratio(x)] if x else ["–", "–"]
                if x:
                    failures, pairs = failures + x["failures"], pairs + x["pairs"]
            cells.append(f"{failures}/{pairs}")
            body.append(cells)
        lines += [f"### {size}, ms a frame", "", *table(head, body, ["---"] + ["--:"] * (len(head) - 1)), ""]
    if doc["speedups"]:
        lines += ["Thread scaling (the 1-thread median over the other setting's; above 1 is faster):", ""]
        lines += [
            f"- {x['method']} at {x['size']}, {setting(x['threads'], x['n_threads'])}: {x['speedup']:.2f}×"
            for x in doc["speedups"]
        ]
        lines.append("")
    lines += speed_real(doc, ms)
    lines += [
        "The methods: `egocomp` estimates each pair with `estimate_motion` and compensates it; "
        "`egocomp-stabilizer` runs `Stabilizer.process(depth, gray)` frame by frame; `egocomp-sequence` is "
        "`estimate_sequence` (the pairs in parallel) and then the compensations, `egocomp-sequence-estimate` "
        "the same without compensating; `egocomp-2-python-threads` is two Python threads each doing "
        "`egocomp`'s work on every pair, its ms the wall time over both threads' frames; `egocomp-seed` is "
        "the default's paper-derived estimate alone (full size, no alignment); `egocomp-reference` is the "
        "NumPy reference of that "
        f"({s['reference_runs']} run, on the first {s['reference_pairs']} frames of each sequence, as it takes "
        "seconds a frame); the rest are the baselines of the evaluation.",
        "",
        "The paper's own Table 2, for context only (MATLAB on an AMD 2.3 GHz: another machine and language), "
        "ms a frame:",
        "",
        *table(
            ["method", "min", "max", "average"],
            [[name, str(v["min"]), str(v["max"]), str(v["average"])] for name, v in doc["paper_table2_ms"].items()],
            ["---", "--:", "--:", "--:"],
        ),
    ]
    set_section(out / "speed.md", "speed", lines, SPEED_HEADER)


def speed_real(doc: dict, ms: Callable[[float], str]) -> list[str]:
    """The real clip's rows of ``egocomp bench`` (none in a document without them)."""
    rb = doc.get("real")
    if not rb:
        return []
    runs = doc["settings"]["runs"]
    sizes = list(dict.fromkeys(r["size"] for r in rb["rows"]))
    lines = [
        f"### The real clip, ms a pair on one thread ({', '.join(sizes)})",
        "",
        f"The shared '{rb['recording']}' clip (a hand-held Kinect, {rb['native']} uint16 range): its "
        f"{rb['frames'] - 1} consecutive pairs, {runs} run{'s' * (runs != 1)}, in a one-thread process of its own. "
        "A pair is the estimate plus the compensation of the current gray image: egocomp from the depth alone, "
        "on one `egocomp.Estimator` held over the clip as a user's stream would hold it; ECC on the gray frames; "
        "the 6-DoF odometries, egocomp's and OpenCV's, with the camera's intrinsics (TUM freiburg 1's, scaled to "
        "each size). "
        "The smaller size is the clip resized nearest-neighbour (`cv2.INTER_NEAREST`, depth and gray). The methods "
        "take turns within each run; the median, mean and 90th percentile are over every pair of every run, the "
        "run medians the smallest and largest run's.",
        "",
    ]
    body = []
    for r in rb["rows"]:
        spread = f"{ms(min(r['run_medians_ms']))}–{ms(max(r['run_medians_ms']))}"
        body.append(
            [
                r["size"],
                f"**{label(r['method'])}**" if r["method"] == "egocomp" else label(r["method"]),
                ms(r["median_ms"]),
                ms(r["mean_ms"]),
                ms(r["p90_ms"]),
                spread,
                "–" if r["ratio"] is None else f"{r['ratio']:.2f}",
                f"{r['failures']}/{r['runs'] * r['pairs']}",
            ]
        )
    head = ["size", "method", "median ms", "mean", "p90", "run medians", "× egocomp", "not estimated"]
    lines += [*table(head, body, ["---", "---"] + ["--:"] * (len(head) - 2)), ""]
    if rb.get("targets"):
        lines += ["The project's targets, against these medians:", ""]
        for x in rb["targets"]:
            verdict = "met" if x["met"] else "**not met**"
            if x["what"] == "ms":
                paper = x.get("paper_ms")
                floor = (
                    ""
                    if paper is None
                    else f"; the paper's stages it makes there and the compensation alone take {ms(paper)} ms"
                )
                lines.append(
                    f"- {label(x['method'])} at most {x['target']:g} ms a pair at {x['size']}: "
                    f"{ms(x['measured'])} ms, {verdict}{floor}."
                )
            else:
                lines.append(
                    f"- {label(x['method'])} at least {x['target']:g}× {label(x['against'])}'s time at {x['size']}: "
                    f"{x['measured']:.2f}×, {verdict}."
                )
        lines.append("")
    seed = [r for r in rb["rows"] if r["method"] == "egocomp-seed"]
    if seed:
        shares = ", ".join(f"{r['failures'] / (r['runs'] * r['pairs']):.0%} at {r['size']}" for r in seed)
        lines += [
            f"{label('egocomp-seed')} (`egocomp-seed`: full size, no alignment) is there for reference. The share "
            f"of the pairs it did not estimate: {shares}; those are compensated with the identity, so its time is "
            "not that of a usable estimate on this clip.",
            "",
        ]
        floors = sorted({x["size"] for x in rb.get("targets", []) if x.get("paper_ms") is not None})
        if floors:
            lines += [
                f"At {', '.join(floors)} the default makes the paper's estimate at the frame's own size, as "
                "`egocomp-seed` does (at 640x480 it halves the frame first), so there `egocomp-seed`'s time is the "
                "part of the default's that comes before the alignment: the alignment and its checks come on top.",
                "",
            ]
    return lines


def criterion(work: Path, out: Path, *, quick: bool, reuse: bool) -> None:
    cargo = shutil.which("cargo")
    if cargo is None:
        sys.exit("cargo is not installed")
    meta = subprocess.run(
        [cargo, "metadata", "--format-version", "1", "--no-deps"], cwd=ROOT, capture_output=True, text=True, check=True
    )
    results = Path(json.loads(meta.stdout)["target_directory"]) / "criterion"
    if reuse:
        runs = load_run(work / "criterion-run.json")
    else:
        extra = ["--", "--warm-up-time", "0.1", "--measurement-time", "0.2", "--sample-size", "10"] if quick else []
        shown = " ".join(["RAYON_NUM_THREADS=1 cargo bench --bench core", *extra])
        runs = [
            run(
                [cargo, "bench", "--bench", "core", *extra],
                shown,
                work / "criterion.log",
                env={"RAYON_NUM_THREADS": "1"},
            )
        ]
        save_run(work / "criterion-run.json", runs)
    sizes = sorted(
        (p.name for p in results.iterdir() if re.fullmatch(r"\d+x\d+", p.name)), key=lambda v: int(v.split("x")[0])
    )
    if not sizes:
        sys.exit(f"no Criterion results under {results}")

    def median(size: str, stage: str) -> tuple[float, int] | None:
        d = results / size / stage / "new"
        if not (d / "estimates.json").exists():
            return None
        ns = json.loads((d / "estimates.json").read_text(encoding="utf-8"))["median"]["point_estimate"]
        bench = json.loads((d / "benchmark.json").read_text(encoding="utf-8"))
        pixels = (bench.get("throughput") or {}).get("Elements") or math.prod(map(int, size.split("x")))
        return ns, pixels

    found = {p.name for size in sizes for p in (results / size).iterdir() if (p / "new" / "estimates.json").exists()}
    stages = [s for s in STAGES if s in found] + sorted(found - set(STAGES))

    def cell(v: tuple[float, int] | None) -> str:
        if v is None:
            return "–"
        ns, pixels = v
        us = ns / 1000
        return f"{us:,.1f} ({ns / pixels:.2f})" if us < 1000 else f"{us:,.0f} ({ns / pixels:.2f})"

    body = [[stage, *(cell(median(size, stage)) for size in sizes)] for stage in stages]
    # The `real` group: results/real/<function>/<size>, the shared clip's uint16 range frames.
    real_dir = results / "real"
    real_sizes = REAL_CRITERION_SIZES if real_dir.is_dir() else ()
    real_body = [
        [function, *(cell(median(f"real/{function}", size)) for size in real_sizes)]
        for function in REAL_CRITERION
        if real_dir.is_dir() and (real_dir / function).is_dir()
    ]
    lines = [
        "## Each stage",
        "",
        *provenance(runs, regenerate="python docs/results/make_results.py --only criterion", quick=quick),
        "The shared reindeer scene, downscaled nearest-neighbour to each size and moved by a known motion; "
        "Criterion's median µs, and ns a pixel in brackets, on one thread.",
        "",
        *table(["stage", *(f"{size} µs (ns/px)" for size in sizes)], body, ["---"] + ["--:"] * len(sizes)),
        "",
        "Each stage row is one frame: `levels` (validity, levels, 3×3 median), `sweep` (histogram, type-2 "
        "curve, maxima), `segmentation`, `features` (the wavelet point sets of the frame's complete objects), "
        "`ellipse_fit` (their fits), `estimates_rejection`, and `compensation` (the bilinear warp of the gray "
        "image). `dwt_frame` is a 2-level DWT of the whole frame with fresh buffers, for scale only: the "
        "pipeline transforms object boxes, into kept buffers. The whole-estimate rows run on a four-frame "
        "stream of the scene moving by (1°, 1.5 px, −1 px) a frame: `estimate` takes two pairs that share no "
        "frame in turn, so each pair is made from scratch; `estimate_stream` takes the pairs in stream order, "
        "as a `Stabilizer` does, so each frame's levels are made once; `estimate_stream_compensate` adds the "
        "warp.",
    ]
    if real_body:
        lines += [
            "",
            "The `real` group: the shared clip's first eight frames (uint16 range, 640×480, and nearest-neighbour "
            "at 176×144), the pairs in stream order on one held `Estimator` with `Config::default()`, each "
            "estimated and its gray image compensated: `estimate_compensate` from the depth alone, "
            "`estimate_compensate_image` with the gray images too, and `estimate_compensate_6dof` and "
            "`estimate_compensate_6dof_image` the same by the 6-DoF odometry, given the clip's camera (TUM "
            "freiburg 1's intrinsics, scaled to the size as `egocomp bench` scales them), its image warped by the "
            "pose's in-plane projection. Criterion's median µs a pair (ns a pixel). OpenCV's odometry, the peer "
            "of the 6-DoF rows, runs in Python only: `egocomp bench` times it beside them (above).",
            "",
            *table(
                ["", *(f"{size} µs (ns/px)" for size in real_sizes)], real_body, ["---"] + ["--:"] * len(real_sizes)
            ),
        ]
    set_section(out / "speed.md", "criterion", lines, SPEED_HEADER)


# --- main --------------------------------------------------------------------------------------


def real(work: Path, out: Path, *, quick: bool, reuse: bool) -> None:
    """The shared real recording scored by ITF (``egocomp evaluate --real``)."""
    from egocomp.data import data_dir

    recording = data_dir() / "tum_fr1_rpy"
    flags = ["--quick"] if quick else []
    if reuse:
        runs = load_run(work / "real-run.json")
    else:
        # freiburg1's intrinsics, as the shared data's README gives them.
        camera = ["--intrinsics", "517.3,516.5,318.6,255.3"]
        shown = " ".join(["egocomp evaluate --real ../shared/data/tum_fr1_rpy --strides 1,3", *camera, *flags])
        argv = [*egocomp_command(), "evaluate", "--real", str(recording), "--strides", "1,3", *camera, *flags]
        runs = [run([*argv, "--out", str(work / "real")], shown, work / "real.log")]
        save_run(work / "real-run.json", runs)
    rows = json.loads((work / "real" / "real.json").read_text(encoding="utf-8"))
    body = [
        [
            str(r["stride"]),
            label(r["method"]),
            str(r["pairs"]),
            f2(r["raw_itf"]),
            f"{r['gain']:+.2f}",
            f"{r['not_ok']:.1%}",
            f"{r['harmed']:.1%}",
            f"{r['helped']:.1%}",
            f2(r["ms_per_pair"]),
        ]
        for r in rows
    ]
    lines = [
        "# A real recording",
        "",
        *provenance(runs, regenerate="python docs/results/make_results.py --only real", quick=quick),
        "The shared hand-held Kinect clip (TUM RGB-D `freiburg1_rpy`, its first 120 frames: 640×480, uint16 "
        "range in metres × 5000, colour and depth paired by timestamp within 20 ms) at frame strides 1 and 3. "
        "ITF is the mean PSNR of consecutive gray frames; the gain is each pair's PSNR after compensation, over "
        "the area both frames cover, minus its PSNR before, averaged over the pairs. A pair is harmed if its "
        "gain is below −0.5 dB and helped if above +0.5 dB. egocomp's modes run on an `Estimator` held for the "
        "recording; the baselines that read disparity get each pair's range as 8-bit nearness over the pair's "
        "range. The times were taken with other work on the machine: see the speed page for timings.",
        "",
        *table(
            ["stride", "method", "pairs", "raw ITF dB", "gain dB", "not ok", "harmed", "helped", "ms a pair"],
            body,
            ["--:", "---", "--:", "--:", "--:", "--:", "--:", "--:", "--:"],
        ),
        "",
        "ECC on the gray image reads the texture that the depth-only methods do not have, and is the most "
        "accurate here. egocomp's default given the gray images too (`egocomp-image`: the alignment's photometric "
        "term beside the depth) is within a tenth of a decibel of it at both strides, harms no pair, and gains more "
        "than OpenCV's RGB-D odometry with the image, at a tenth of ECC's time. Of the depth-only methods, "
        "egocomp's default gains the most at stride 3 and is level with OpenCV's depth-only odometry at "
        "stride 1, at a fraction of its time; it estimates every pair and harms none. Its paper-derived "
        "estimate alone fails most"
        " pairs, because the walls and desks of a room reach the frame's edge, so no object is wholly in "
        "view; the alignment carries them. Open3D's odometry estimates every pair at both strides. Depth only"
        " (its tensor pipeline's point-to-plane odometry) it is on a par with OpenCV's; its hybrid term gains"
        " little from the image, unlike OpenCV's, and is the slowest method here.",
    ]
    write(out / "real.md", lines)


def confidence(work: Path, out: Path, *, quick: bool, reuse: bool) -> None:
    """Whether ``Motion.confidence`` ranks the error (``python -m egocomp.lab.confidence``)."""
    dest = work / "confidence"
    if reuse:
        runs = load_run(work / "confidence-run.json")
    else:
        flags = ["--quick"] if quick else []
        shown = " ".join(["python -m egocomp.lab.confidence", *flags, "--out", "DIR"])
        argv = [sys.executable, "-m", "egocomp.lab.confidence", *flags, "--out", str(dest)]
        runs = [run(argv, shown, work / "confidence.log")]
        save_run(work / "confidence-run.json", runs)
    doc = json.loads((dest / "confidence.json").read_text(encoding="utf-8"))
    summaries = doc["summaries"]

    def rho(v: float | None, p: float | None) -> str:
        return "–" if v is None else f"{v:+.3f} (p = {p:.2g})" if p is not None else f"{v:+.3f}"

    overview = [
        [
            s["group"].replace(s["method"], label(s["method"]), 1),
            s["quality"],
            str(s["pairs"]),
            str(s["failed"]),
            rho(s["rho"], s["p_value"]),
            rho(s["rho_candidate"], s["p_candidate"]) if s["rho_candidate"] is not None else "–",
            rho(s["rho_psnr_after"], None) if s["rho_psnr_after"] is not None else "–",
        ]
        for s in summaries
    ]
    sections = []
    for s in summaries:
        if not s["deciles"]:
            continue
        quality = s["quality"]
        body = [
            [str(k), f"{d['low']:.3f}–{d['high']:.3f}", str(d["pairs"]), f2(d["median"]), f2(d["p90"])]
            for k, d in enumerate(s["deciles"], 1)
        ]
        sections += [
            f"### {s['group'].replace(s['method'], label(s['method']), 1)}",
            "",
            *table(
                ["decile", "confidence", "pairs", f"median {quality}", f"90th pct {quality}"],
                body,
                ["--:", "---", "--:", "--:", "--:"],
            ),
            "",
        ]
    lines = [
        "# Does the confidence mean something?",
        "",
        *provenance(runs, regenerate="python docs/results/make_results.py --only confidence", quick=quick),
        "With the default `EstimatorConfig()` a motion's `confidence` is `1 / (1 + u)`, with `u` the end-point "
        "error (pixels, half a diagonal from the centre) that the alignment's Gauss–Newton covariance predicts: "
        "the Huber-weighted residual variance of the finest level's edge pixels times the inverse of their normal "
        "matrix. For the paper's estimate alone (`EstimatorConfig(max_pixels=0, refine=False)`, "
        f'"{label("egocomp-seed")}") it is the inlier fraction of the ellipse estimates. A confidence means '
        "something if a higher one goes with a smaller error.",
        "",
        "- **Ground truth.** The evaluation's gait sequences (`egocomp evaluate`'s defaults: every shared "
        "Middlebury scene, one 30-frame gait cycle, at 176×144 and native size). A pair's error is its "
        "end-point error: the largest distance, over the frame's four corners, between where the estimated and "
        "the true motion carry the corner (for two rigid motions, the largest over the whole frame).",
        "- **The real clip.** The shared `tum_fr1_rpy` (120 frames, 640×480) at strides 1 and 3, on an "
        "`Estimator` held for the clip, has no ground truth: a pair's quality is its PSNR gain, the PSNR of the "
        "gray frames after compensation (over the area both cover) minus before, as on the real-recording page. "
        "There a good confidence correlates *positively* with the gain.",
        "- **The figures.** Only estimated pairs enter (a failed pair's confidence is 0 by definition). Spearman's "
        "rank correlation between confidence and quality with its p-value; deciles by the confidence's average "
        "rank, so tied confidences share a decile (the paper's inlier fractions are mostly exactly 1) and a "
        "decile row may hold more or fewer than a tenth of the pairs. The candidate is a cost ratio computed "
        "in the lab from the two depth frames, not the core's: 1 − (the mean Huber loss, scale 8 levels, of the "
        "previous frame minus the current one compensated by the estimate, nearest-neighbour, over the pixels "
        "valid in both) / (the same of the identity), clipped to [0, 1].",
        "",
        *table(
            [
                "group",
                "quality",
                "pairs",
                "not estimated",
                "rho (confidence)",
                "rho (candidate)",
                "rho with PSNR after",
            ],
            overview,
            ["---", "---", "--:", "--:", "--:", "--:", "--:"],
        ),
        "",
        "What it shows (this text was written from the figures of the page's first run; check it against the "
        "tables when they change):",
        "",
        "- **The default's confidence ranks its errors.** On the gait sequences, whose errors are sub-pixel (a "
        "median of a few tenths of a pixel at 176×144, a tenth at native size), rho is negative at both sizes "
        "(clearly at 176×144, weakly at native size) and the most confident decile's median error is below the "
        "least confident one's; on the evaluation's "
        "random sequences at 176×144 (motions up to ±10° and ±15 px) the pairs the default misses by more than "
        "5 px are the least confident of 435 (`tests/test_confidence.py`). The correlation is moderate: within "
        "sub-pixel errors much of what is left is resampling noise that no residual measure sees.",
        "- **The paper's inlier fraction has the wrong sign.** An inlier fraction of exactly 1 comes from few "
        "estimates (a median of 2, from one object, where a fraction below 1 has 8 at 176×144 and 18 at native "
        "size), which are the least reliable; the most confident decile has the largest errors.",
        "- **A residual cost ratio ranks the paper estimate's errors well** (the candidate column), whose errors "
        "span pixels, but not the default's sub-pixel ones.",
        "- **On the real clip** the default's confidence goes with the PSNR gain at both strides (rho +0.3, "
        "p < 0.05): the pairs it trusts least are the ones it aligns least well. The paper's estimate is made on "
        "too few pairs to say anything.",
        "",
        "## Deciles",
        "",
        *sections,
    ]
    write(out / "confidence.md", lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--only", default=",".join(PARTS), help="comma-separated parts of %(default)s")
    parser.add_argument("--quick", action="store_true", help="a fast smoke run of each part (not results)")
    parser.add_argument("--reuse", action="store_true", help="write the pages from the outputs already in --work")
    parser.add_argument(
        "--work", default=str(ROOT / "out" / "results"), help="the commands' outputs (default: %(default)s)"
    )
    parser.add_argument(
        "--out", help="where the pages go (default: docs/results, or docs/_build/results-quick with --quick)"
    )
    parser.add_argument("--no-readme", action="store_true", help="leave the README's results table as it is")
    args = parser.parse_args(argv)
    parts = [p for p in args.only.split(",") if p]
    unknown = sorted(set(parts) - set(PARTS))
    if unknown:
        parser.error(f"--only takes parts of {', '.join(PARTS)}, got {', '.join(unknown)}")
    work = Path(args.work) / ("quick" if args.quick else "full")
    out = Path(args.out) if args.out else (ROOT / "docs" / "_build" / "results-quick" if args.quick else HERE)
    work.mkdir(parents=True, exist_ok=True)
    for part in PARTS:
        if part not in parts:
            continue
        print(f"[{part}]", flush=True)
        if part == "accuracy":
            accuracy(work, out, quick=args.quick, reuse=args.reuse)
        elif part == "evaluation":
            evaluation(work, out, quick=args.quick, reuse=args.reuse, readme=not args.no_readme)
        elif part == "real":
            real(work, out, quick=args.quick, reuse=args.reuse)
        elif part == "confidence":
            confidence(work, out, quick=args.quick, reuse=args.reuse)
        elif part == "stabilize":
            stabilize(work, out, quick=args.quick, reuse=args.reuse)
        elif part == "batch":
            batch(work, out, quick=args.quick, reuse=args.reuse)
        elif part == "recognition":
            recognition(work, out, quick=args.quick, reuse=args.reuse)
        elif part == "speed":
            speed(work, out, quick=args.quick, reuse=args.reuse)
        else:
            criterion(work, out, quick=args.quick, reuse=args.reuse)
    return 0


if __name__ == "__main__":
    sys.exit(main())
