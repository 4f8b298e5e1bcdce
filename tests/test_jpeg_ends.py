"""Where a JPEG ends: cut-off image data is refused (exit 3), while bytes after a complete
picture (a phone's motion photo, a camera's trailer, padding) and a PNG named .jpg are read."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from aerovis.sources.images import looks_truncated, read_image


def _jpeg(size: tuple[int, int] = (120, 160), progressive: bool = False) -> bytes:
    rng = np.random.default_rng(4)
    image = rng.integers(0, 255, (*size, 3), dtype=np.uint8)
    flags = [cv2.IMWRITE_JPEG_QUALITY, 90, cv2.IMWRITE_JPEG_PROGRESSIVE, int(progressive)]
    return cv2.imencode(".jpg", image, flags)[1].tobytes()


def _with_thumbnail(jpeg: bytes) -> bytes:
    """`jpeg` with an APP1 segment holding a whole small JPEG, as EXIF keeps a thumbnail:
    its end-of-image marker comes before the main picture's data."""
    thumbnail = _jpeg((16, 16))
    payload = b"Exif\x00\x00" + thumbnail
    return jpeg[:2] + b"\xff\xe1" + (len(payload) + 2).to_bytes(2, "big") + payload + jpeg[2:]


@pytest.mark.parametrize("extra", [b"MotionPhoto_Data" + b"\x00\x00\x00\x18ftypmp42" * 40,
                                   b"\x00" * 4096, b"\xff" * 300, b"\r\n"],
                         ids=["motion-photo", "zero-padding", "ff-padding", "newline"])
def test_bytes_after_a_whole_picture_are_no_cut(tmp_path: Path, extra: bytes) -> None:
    path = tmp_path / "photo.jpg"
    path.write_bytes(_jpeg() + extra)
    assert not looks_truncated(path)
    image = read_image(path)
    assert image is not None and image.shape == (120, 160, 3)


@pytest.mark.parametrize("progressive", [False, True], ids=["baseline", "progressive"])
def test_a_picture_cut_in_its_data_is_cut_even_after_a_thumbnail(tmp_path: Path,
                                                                 progressive: bool) -> None:
    whole = _with_thumbnail(_jpeg(progressive=progressive))
    path = tmp_path / "photo.jpg"
    path.write_bytes(whole)
    assert not looks_truncated(path) and read_image(path) is not None
    path.write_bytes(whole[: len(whole) * 2 // 3])  # the thumbnail's end marker survives
    assert looks_truncated(path) and read_image(path) is None
    path.write_bytes(whole[:40])  # cut inside the thumbnail's segment
    assert looks_truncated(path)


def test_a_png_named_jpg_is_read(tmp_path: Path, cli) -> None:
    path = tmp_path / "frame.jpg"
    path.write_bytes(cv2.imencode(".png", np.full((60, 80, 3), 128, np.uint8))[1].tobytes())
    assert not looks_truncated(path)
    result = cli("detect", path, "-p", "red-obstacle-paper", "-q")
    assert result.code == 0, result.stderr
    assert len(result.stdout.splitlines()) == 1
