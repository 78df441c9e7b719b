"""Image files decoded as OpenCV's ``imread(..., IMREAD_UNCHANGED)`` returns them: PNGs by the core,
with OpenCV's ``imdecode`` as the oracle over every kind of PNG, and any other format by OpenCV."""

from __future__ import annotations

import io as bytes_io
import zlib

import cv2
import numpy as np
import pytest
from egocomp import io
from PIL import Image

RNG = np.random.default_rng(7)


def _cv2(array: np.ndarray) -> bytes:
    ok, data = cv2.imencode(".png", array)
    assert ok
    return data.tobytes()


def _pil(image: Image.Image, **options: object) -> bytes:
    out = bytes_io.BytesIO()
    image.save(out, "PNG", **options)
    return out.getvalue()


def _pngs() -> dict[str, bytes]:
    u8 = RNG.integers(0, 256, (37, 53, 4), dtype=np.uint8)
    u16 = RNG.integers(0, 65536, (37, 53, 4), dtype=np.uint16)
    palette = Image.fromarray(u8[..., :3], "RGB").quantize(64)
    return {
        "gray 8": _cv2(u8[..., 0]),
        "gray 16 (range)": _cv2(u16[..., 0]),
        "BGR 8": _cv2(u8[..., :3]),
        "BGR 16": _cv2(u16[..., :3]),
        "BGRA 8": _cv2(u8),
        "BGRA 16": _cv2(u16),
        "gray 1-bit": _pil(Image.fromarray(u8[..., 0] > 127)),
        "gray + alpha": _pil(Image.fromarray(u8[..., :2], "LA")),
        "palette": _pil(palette),
        "palette + transparency": _pil(palette, transparency=5),
        "gray + transparency": _pil(Image.fromarray(u8[..., 0], "L"), transparency=9),
        "RGB + transparency": _pil(Image.fromarray(u8[..., :3], "RGB"), transparency=(1, 2, 3)),
        "best compression": cv2.imencode(".png", u8[..., :3], [cv2.IMWRITE_PNG_COMPRESSION, 9])[1].tobytes(),
    }


PNGS = _pngs()


@pytest.mark.parametrize("kind", PNGS)
def test_a_png_decodes_to_opencvs_array(kind):
    data = PNGS[kind]
    expected = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    got = io.decode_image(data, kind)
    assert got.dtype == expected.dtype and got.shape == expected.shape, (got.dtype, got.shape, expected.shape)
    np.testing.assert_array_equal(got, expected)
    assert got.flags.c_contiguous and got.flags.writeable


def test_the_shared_clip_decodes_as_opencv_reads_it(data_dir):
    for folder in ("depth", "rgb"):
        path = sorted((data_dir / "tum_fr1_rpy" / folder).glob("*.png"))[0]
        np.testing.assert_array_equal(
            io.decode_image(path.read_bytes(), str(path)), cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        )


@pytest.mark.parametrize("cut", ["header", "data", "end"])
def test_a_broken_png_names_the_file_and_what_is_wrong(tmp_path, cut):
    data = PNGS["gray 16 (range)"]
    broken = {"header": data[:20], "data": data[: len(data) // 2], "end": data[:-12]}[cut]
    path = tmp_path / "broken.png"
    path.write_bytes(broken)
    with pytest.raises(ValueError, match=rf"{path} cannot be decoded as an image: not a readable PNG: \w"):
        io.read_depth(path)


def test_other_formats_and_a_png_under_another_name_decode_by_their_bytes(tmp_path):
    image = RNG.integers(0, 256, (20, 30, 3), dtype=np.uint8)
    (tmp_path / "a.bmp").write_bytes(cv2.imencode(".bmp", image)[1].tobytes())
    (tmp_path / "b.tif").write_bytes(PNGS["BGR 8"])  # a PNG whatever its name says
    np.testing.assert_array_equal(io.read_image(tmp_path / "a.bmp"), image)
    assert io.read_image(tmp_path / "b.tif").shape == (37, 53, 3)
    (tmp_path / "empty.png").write_bytes(b"")
    (tmp_path / "text.png").write_bytes(b"not an image")
    for name in ("empty.png", "text.png"):
        with pytest.raises(ValueError, match=rf"{tmp_path / name} cannot be decoded as an image$"):
            io.read_image(tmp_path / name)


def test_a_png_too_large_for_the_core_is_refused_before_it_is_inflated():
    # A header that claims 2^15 × 2^15 pixels before a small frame's data.
    data = bytearray(PNGS["gray 8"])
    data[16:24] = (1 << 15).to_bytes(4, "big") * 2
    data[29:33] = zlib.crc32(bytes(data[12:29])).to_bytes(4, "big")
    with pytest.raises(ValueError, match="huge.png cannot .*at most 134217728 pixels, got 32768×32768"):
        io.decode_image(bytes(data), "huge.png")
