"""Many recordings at once: ``egocomp stabilize`` as one Dask task a recording, on a
``LocalCluster`` of this machine or on any cluster a scheduler address names.

A recording is sequential for the stabiliser (each frame is estimated against the last), so the
unit of work is the recording. Each task writes its outputs into a hidden temporary folder beside
its final one and renames it when whole, so a worker killed mid-task (which Dask answers by running
the task again elsewhere) never leaves a half-written output under the final name. A recording that
fails (an unreadable file, a bad topic) gives a failed row with its message, and the others go on.
A re-run skips each recording whose outputs are there with the same configuration and input
fingerprint, so a batch resumes where it stopped.

Threads: the default cluster runs one worker process a core, each with one thread, and each
worker's Rust core with one rayon thread (``RAYON_NUM_THREADS=1``), so N recordings use N cores
and the core's own threads do not oversubscribe them. Workers of another cluster keep their own
settings; set ``RAYON_NUM_THREADS`` there as the cluster's cores per worker say.

Needs the ``batch`` extra (``pip install 'egocomp[batch]'``): Dask's distributed scheduler and
pyarrow for the Parquet summary.
"""

from __future__ import annotations

import dataclasses
import glob
import hashlib
import json
import os
import shutil
import socket
import time
import uuid
from collections.abc import Iterable, Sequence
from importlib.metadata import version
from pathlib import Path
from typing import Any

from .config import EstimatorConfig
from .extras import load

__all__ = ["COLUMNS", "OPENING", "expand", "local_cluster", "report", "run", "stabilize_one", "write_summary"]

SUMMARY = "summary.json"
MOTIONS = "motions.csv"
VIDEO = "stabilized.mp4"
# The run's summary table: one row a recording.
# The output's metrics from the stabilize summary (egocomp.quality), one column each.
QUALITY = ("ss", "ssd", "shake_px", "shake_deg", "cropping_ratio", "uncovered", "repeated")
COLUMNS = (
    "recording",
    "name",
    "status",
    "frames",
    "not_estimated",
    "failures",
    "itf_before",
    "itf_after",
    *QUALITY,
    "ms_per_frame",
    "seconds",
    "worker",
    "egocomp_version",
    "config_hash",
    "fingerprint",
    "message",
)


Source = tuple[Path, "Path | None"]  # a recording, and the images beside a folder of depth frames


def expand(spec: str | os.PathLike[str] | Iterable[str | os.PathLike[str]]) -> list[Source]:
    """The recordings a batch names, each with its images if it is a folder of depth frames with
    its images apart: a manifest, a glob pattern or a path, or a sequence of those.

    A manifest is a ``.txt`` file of one recording a line, or a ``.csv`` file with a ``recording``
    column and optionally an ``images`` column; relative paths are relative to the manifest. A
    recording that is not there is kept, to fail as its own row.

    Raises
    ------
    FileNotFoundError
        A pattern that matches nothing, named.
    """
    if not isinstance(spec, (str, os.PathLike)):
        return [s for item in spec for s in expand(item)]
    path = Path(spec)
    if path.is_file() and path.suffix.lower() in (".txt", ".csv"):
        import csv

        def beside(text: str) -> Path:
            p = Path(text.strip())
            return p if p.is_absolute() else path.parent / p

        text = path.read_text()
        if path.suffix.lower() == ".csv":
            rows = list(csv.DictReader(text.splitlines()))
            if rows and "recording" not in rows[0]:
                raise ValueError(f"{path} has no 'recording' column (it has {', '.join(rows[0])})")
            return [(beside(r["recording"]), beside(r["images"]) if r.get("images") else None) for r in rows]
        lines = [line.strip() for line in text.splitlines()]
        return [(beside(line), None) for line in lines if line and not line.startswith("#")]
    if glob.has_magic(str(spec)):
        found = sorted(Path(p) for p in glob.glob(str(spec)))
        if not found:
            raise FileNotFoundError(f"{spec} matches no recording")
        return [(p, None) for p in found]
    return [(path, None)]


def _names(paths: Sequence[Path]) -> list[str]:
    """An output folder name a recording: its stem, and where two share one, a hash of its path."""
    stems = [p.stem if p.suffix else p.name for p in paths]
    return [
        s if stems.count(s) == 1 else f"{s}-{hashlib.sha1(str(p.resolve()).encode()).hexdigest()[:8]}"
        for s, p in zip(stems, paths)
    ]


def config_hash(options: dict[str, Any]) -> str:
    """What the outputs depend on besides the input: the options and egocomp's version."""
    plain = {
        k: {type(v).__name__: dataclasses.asdict(v)} if dataclasses.is_dataclass(v) and not isinstance(v, type) else v
        for k, v in sorted(options.items())
    }
    text = json.dumps({"options": plain, "egocomp": version("egocomp")}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def fingerprint(path: Path) -> str:
    """The input's identity: each file's path, size and modification time (a folder's, recursively)."""
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    text = "\n".join(f"{p.relative_to(path.parent)} {p.stat().st_size} {p.stat().st_mtime_ns}" for p in files)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _worker() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()}"


OPENING = ("format", "depth_topic", "image_topic", "depth_kind", "depth_scale")  # open_recording's options


def stabilize_one(
    path: str,
    out_dir: str,
    name: str,
    options: dict[str, Any],
    *,
    images: str | None = None,
    video: bool = False,
    force: bool = False,
) -> dict[str, Any]:
    """One recording's task: its outputs in ``out_dir/name`` (``motions.csv``, ``summary.json``, and
    ``stabilized.mp4`` with ``video``), and its summary row. It raises nothing for a recording that
    fails: the row says ``failed`` and why."""
    from . import io, pipeline

    source, final = Path(path), Path(out_dir) / name
    start = time.perf_counter()
    row: dict[str, Any] = dict.fromkeys(COLUMNS)
    row.update(recording=str(source), name=name, worker=_worker(), egocomp_version=version("egocomp"))
    row["config_hash"] = config_hash({**options, "video": video})
    try:
        row["fingerprint"] = fingerprint(source) + ("" if images is None else fingerprint(Path(images)))
        done = final / SUMMARY
        if not force and done.is_file():
            kept = json.loads(done.read_text())
            if (kept["config_hash"], kept["fingerprint"]) == (row["config_hash"], row["fingerprint"]):
                return {**kept, "status": "skipped"}
        partial = Path(out_dir) / f".{name}.partial-{uuid.uuid4().hex[:8]}"
        partial.mkdir(parents=True)
        try:
            opening = {k: options[k] for k in OPENING if options.get(k) is not None}
            running = {k: v for k, v in options.items() if k not in OPENING}
            recording = io.open_recording(source, images=images, **opening)
            summary = pipeline.stabilize(
                recording, partial / VIDEO if video else None, motions=partial / MOTIONS, **running
            )
            row.update(
                status="done",
                frames=summary.frames_in,
                not_estimated=sum(summary.not_estimated.values()),
                failures=json.dumps(summary.not_estimated),
                itf_before=summary.itf_before,
                itf_after=summary.itf_after,
                **{k: None if summary.quality is None else getattr(summary.quality, k) for k in QUALITY},
                ms_per_frame=summary.ms_per_frame,
                seconds=time.perf_counter() - start,
            )
            (partial / SUMMARY).write_text(json.dumps(row, indent=1) + "\n")
            _replace(partial, final)
        finally:
            shutil.rmtree(partial, ignore_errors=True)
    except Exception as exc:  # any recording's failure is its own row: the batch goes on
        row.update(status="failed", message=f"{type(exc).__name__}: {exc}", seconds=time.perf_counter() - start)
    return row


def _replace(partial: Path, final: Path) -> None:
    """``partial`` under the name ``final``; an older ``final`` is moved aside first and removed."""
    old = None
    if final.exists():
        old = final.with_name(f".{final.name}.old-{uuid.uuid4().hex[:8]}")
        os.replace(final, old)
    os.replace(partial, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def local_cluster(workers: int | None = None) -> Any:
    """The ``LocalCluster`` :func:`run` starts: ``workers`` processes (one a core by default) of one
    thread each, the Rust core's rayon pool of one thread in each.

    Dask starts its workers with ``MALLOC_TRIM_THRESHOLD_=65536``, which also turns off glibc's
    adaptive mmap threshold, so every array above 128 KiB is mapped and unmapped afresh: that
    tripled the time of a stabilisation's per-frame arrays in a worker. The workers here are
    started without it (Dask's other variables, one thread for OpenMP, MKL and OpenBLAS, stay).
    """
    distributed = load("distributed", "egocomp batch")
    import dask

    environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ"))
    environ.pop("MALLOC_TRIM_THRESHOLD_", None)
    saved = os.environ.get("MALLOC_TRIM_THRESHOLD_")
    # The nanny sets these in this process's environment before it spawns a worker; restore it.
    with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}):
        cluster = distributed.LocalCluster(
            n_workers=workers or os.cpu_count() or 1,
            threads_per_worker=1,
            processes=True,
            env={"RAYON_NUM_THREADS": "1"},
            dashboard_address=":0",
        )
    if saved is not None:
        os.environ["MALLOC_TRIM_THRESHOLD_"] = saved
    return cluster


def _client(scheduler: str | None, workers: int | None) -> tuple[Any, Any]:
    """A client of the cluster at ``scheduler``, or of a new :func:`local_cluster` (and the cluster,
    to close)."""
    distributed = load("distributed", "egocomp batch")
    if scheduler is not None:
        return distributed.Client(scheduler), None
    cluster = local_cluster(workers)
    return distributed.Client(cluster), cluster


def run(
    recordings: str | os.PathLike[str] | Iterable[str | os.PathLike[str]],
    out_dir: str | os.PathLike[str],
    client: Any = None,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    video: bool = False,
    force: bool = False,
    progress: bool = False,
    **options: Any,
) -> list[dict[str, Any]]:
    """Stabilise every recording, one Dask task each, and write the run's summary.

    Parameters
    ----------
    recordings : path, glob pattern, manifest, or a sequence of them
        See :func:`expand`.
    out_dir : path
        Each recording's outputs go to ``out_dir/<name>/``; the run's summary to
        ``out_dir/summary.csv`` and ``out_dir/summary.parquet``.
    client : distributed.Client, optional
        The cluster to run on; else one at ``scheduler``; else a new ``LocalCluster`` of
        ``workers`` processes (one a core by default), closed at the end.
    video : bool
        Write each recording's stabilised video too.
    force : bool
        Redo recordings whose outputs are already there and up to date.
    progress : bool
        A progress bar over the recordings (tqdm, on stderr).
    **options
        :func:`egocomp.pipeline.stabilize`'s options, and :func:`egocomp.io.open_recording`'s
        (``format``, ``depth_topic``, ``image_topic``, ``depth_kind``, ``depth_scale``).

    Returns
    -------
    list of dict
        One row a recording, in order, with the keys of :data:`COLUMNS`; ``status`` is ``done``,
        ``skipped`` (up to date) or ``failed`` (``message`` says why).
    """
    sources = expand(recordings)
    paths = [p for p, _ in sources]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = _names(paths)
    config = options.get("config")
    if config is not None and not isinstance(config, EstimatorConfig):
        raise TypeError(f"config must be an EstimatorConfig, got {type(config).__name__}")
    own, made = None, client is None
    if made:
        client, own = _client(scheduler, workers)
    try:
        distributed = load("distributed", "egocomp batch")
        futures = [
            client.submit(
                stabilize_one,
                str(p),
                str(out),
                n,
                options,
                images=None if i is None else str(i),
                video=video,
                force=force,
                key=f"stabilize-{n}-{uuid.uuid4().hex[:8]}",
                pure=False,
            )
            for (p, i), n in zip(sources, names)
        ]
        done = distributed.as_completed(futures)
        if progress:
            from tqdm import tqdm

            done = tqdm(done, total=len(futures), desc="recordings", unit="recording", delay=1.0)
        for _ in done:
            pass
        rows = []
        for p, n, f in zip(paths, names, futures):
            try:
                rows.append(f.result())
            except Exception as exc:  # the task's worker kept dying: Dask gave up on it
                row = dict.fromkeys(COLUMNS)
                row.update(recording=str(p), name=n, status="failed", message=f"{type(exc).__name__}: {exc}")
                rows.append(row)
    finally:
        if made:
            client.close()
        if own is not None:
            own.close()
    # A task whose worker was killed left its hidden partial folder; every task has ended now.
    for stale in out.glob(".*.partial-*"):
        shutil.rmtree(stale, ignore_errors=True)
    write_summary(rows, out)
    return rows


def write_summary(rows: Sequence[dict[str, Any]], out_dir: Path) -> dict[str, Path]:
    """``summary.csv`` and ``summary.parquet`` in ``out_dir``, each written whole then renamed.

    The rows are merged into a ``summary.csv`` already there, keyed by ``recording``: a recording
    of ``rows`` replaces its old row, and the old rows of recordings not in ``rows`` stay, so a
    re-run on a subset keeps the rest of the campaign's summary.
    """
    import csv

    pa = load("pyarrow", "egocomp batch")
    import pyarrow.parquet as parquet

    paths = {"csv": out_dir / "summary.csv", "parquet": out_dir / "summary.parquet"}
    merged = {r["recording"]: dict(r) for r in _read_summary(paths["csv"], pa)}
    merged.update((r["recording"], dict(r)) for r in rows)
    table = pa.Table.from_pylist([{c: r.get(c) for c in COLUMNS} for r in merged.values()], schema=_schema(pa))
    partial = out_dir / ".summary.partial.csv"
    with open(partial, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(table.to_pylist())
    os.replace(partial, paths["csv"])
    partial = out_dir / ".summary.partial.parquet"
    parquet.write_table(table, partial)
    os.replace(partial, paths["parquet"])
    return paths


def _read_summary(path: Path, pa: Any) -> list[dict[str, Any]]:
    """The rows of a ``summary.csv`` :func:`write_summary` wrote, typed as its schema (empty cells
    None); none if there is no such file."""
    import csv

    if not path.is_file():
        return []
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    schema = _schema(pa)
    kinds = {c: schema.field(c).type for c in COLUMNS}

    def typed(column: str, text: str | None) -> Any:
        if text is None or text == "":
            return None
        kind = kinds.get(column)
        if kind == pa.int64():
            return int(text)
        return float(text) if kind == pa.float64() else text

    return [{c: typed(c, r.get(c)) for c in COLUMNS} for r in rows if r.get("recording")]


def _schema(pa: Any) -> Any:
    numbers = {"frames": pa.int64(), "not_estimated": pa.int64(), "repeated": pa.int64()}
    reals = ("itf_before", "itf_after", *QUALITY, "ms_per_frame", "seconds")
    return pa.schema([(c, numbers.get(c, pa.float64() if c in reals else pa.string())) for c in COLUMNS])


def report(rows: Sequence[dict[str, Any]], out_dir: str | os.PathLike[str]) -> str:
    """The run as ``egocomp batch`` prints it: the counts, and the summary's paths."""
    count = {s: sum(r["status"] == s for r in rows) for s in ("done", "skipped", "failed")}
    frames = sum(r["frames"] or 0 for r in rows if r["status"] == "done")
    seconds = sum(r["seconds"] or 0.0 for r in rows if r["status"] == "done")
    lines = [
        f"{len(rows)} recordings: {count['done']} done, {count['skipped']} up to date, {count['failed']} failed",
        f"{frames} frames stabilised in {seconds:.1f} s of task time",
        f"wrote {Path(out_dir) / 'summary.csv'} and {Path(out_dir) / 'summary.parquet'}",
    ]
    return "\n".join(lines)
