"""egocomp.io.motions: the motion file's columns, a frame's row, and the reader of what the writer
wrote, both sides of the one format."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from egocomp import Stabilizer, io
from egocomp.data import load_sample
from egocomp.io import motions
from egocomp.io.writers import MotionWriter
from helpers import warp_depth


@pytest.fixture(scope="module")
def rows():
    """The rows of a short run: the sample and the sample moved, then a frame with no depth."""
    depth, _ = load_sample()
    stabilizer = Stabilizer()  # live: the frames come out at the end of this short stream
    frames = [depth, warp_depth(depth, 2.0, 3.0, -1.0), warp_depth(depth, -1.0, 0.0, 2.0), np.zeros_like(depth)]
    done = [f for f in (stabilizer.process(d) for d in frames) if f is not None] + stabilizer.finish()
    assert len(done) == len(frames)
    return [(frame, motions.row(k, None if k == 1 else 0.1 * k, frame)) for k, frame in enumerate(done)]


def test_a_row_holds_every_column_from_the_frame(rows):
    assert io.COLUMNS is motions.COLUMNS
    for k, (frame, row) in enumerate(rows):
        assert tuple(row) == motions.COLUMNS
        assert row["frame"] == k
        m, c = frame.motion, frame.cumulative
        assert (row["dx"], row["dy"], row["da"], row["ok"]) == (m.tx, m.ty, m.rotation_deg, m.ok)
        assert (row["x"], row["y"], row["a"]) == (c.tx, c.ty, c.rotation_deg)
    assert rows[1][1]["ok"] and rows[1][1]["failure"] == ""
    assert not rows[3][1]["ok"] and rows[3][1]["failure"] == rows[3][0].motion.failure.name.lower()


@pytest.mark.parametrize("suffix", [".csv", ".jsonl"])
def test_the_reader_gives_back_what_the_writer_wrote(rows, tmp_path, suffix):
    path = tmp_path / f"m{suffix}"
    with MotionWriter(path) as writer:
        for _, row in rows:
            writer.write(row)
    if suffix == ".jsonl":
        lines = path.read_text().splitlines()
        back = [motions.typed_row(json.loads(line), f"line {k}") for k, line in enumerate(lines)]
    else:
        back = motions.read_motions(path)
    assert len(back) == len(rows)
    for (_, row), got in zip(rows, back):
        for name in motions.COLUMNS:
            want = row[name]
            if name == "failure" and want == "":
                want = None
            if isinstance(want, float) and not isinstance(want, bool):
                assert got[name] == pytest.approx(want, abs=1e-6) if math.isfinite(want) else got[name] is None
            else:
                assert got[name] == want, name


def test_the_reader_names_a_bad_value_and_a_missing_column(tmp_path):
    path = tmp_path / "m.csv"
    path.write_text(",".join(motions.COLUMNS[:-1]) + "\n")
    with pytest.raises(ValueError, match="lacks the column smooth_a"):
        motions.read_motions(path)
    row = dict.fromkeys(motions.COLUMNS, "0")
    row["ok"] = "maybe"
    with pytest.raises(ValueError, match="here: ok must be true or false, got 'maybe'"):
        motions.typed_row(row, "here")
