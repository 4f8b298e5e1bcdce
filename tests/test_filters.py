"""`blur` leaves out the Gaussian taps OpenCV's 8-bit fixed-point kernel rounds to zero: the
pixels must be exactly those of the kernel asked for, on real frames, photos and noise."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from aerovis.frame import Frame
from aerovis.stages.base import FrameContext, StageSetup
from aerovis.stages.filters import Blur, BlurParams, smallest_equal_gaussian

from conftest import CLIP, SAMPLES

SETUP = StageSetup(base_dir=Path("."))


def blurred_by_stage(stage: Blur, image: np.ndarray) -> np.ndarray:
    ctx = FrameContext(frame=Frame("test", 0, None, image), image=image)
    stage.process(ctx)
    return ctx.image


def real_images() -> list[np.ndarray]:
    """A few frames of the sample clip and the facade photos (their own sizes)."""
    capture = cv2.VideoCapture(str(CLIP))
    frames = [capture.read()[1] for _ in range(3)]
    capture.release()
    photos = [cv2.imread(str(path)) for path in sorted((SAMPLES / "facades").glob("*.jpg"))[:3]]
    return [image for image in frames + photos if image is not None]


def test_seed001s_blur_runs_with_seven_taps_and_gives_the_nine_tap_pixels() -> None:
    stage = Blur(BlurParams(kind="gaussian", kernel_px=9, sigma=1.0), SETUP)
    rng = np.random.default_rng(7)
    noise = [rng.integers(0, 256, shape, np.uint8) for shape in ((37, 53, 3), (120, 160))]
    images = real_images() + noise
    assert len(images) >= 6
    for image in images:
        assert np.array_equal(blurred_by_stage(stage, image),
                              cv2.GaussianBlur(image, (9, 9), 1.0))
    assert stage.gaussian_px(images[0]) == 7  # the outer taps are zeros in fixed point


@pytest.mark.parametrize(("kernel_px", "sigma"), [(9, 3.0), (5, 1.0), (7, 0.0), (3, 0.8)])
def test_a_kernel_whose_taps_all_count_is_kept(kernel_px: int, sigma: float) -> None:
    """Wide sigmas, small kernels and sigma 0 (derived from the size) keep every tap."""
    stage = Blur(BlurParams(kind="gaussian", kernel_px=kernel_px, sigma=sigma), SETUP)
    image = real_images()[0]
    assert stage.gaussian_px(image) == kernel_px
    assert np.array_equal(blurred_by_stage(stage, image),
                          cv2.GaussianBlur(image, (kernel_px, kernel_px), sigma))


def test_a_very_narrow_gaussian_may_shrink_to_the_identity() -> None:
    """A sigma so small that only the centre tap is non-zero is a copy of the image."""
    assert smallest_equal_gaussian(9, 0.2, (40, 60, 3)) == 1
    image = real_images()[0]
    stage = Blur(BlurParams(kind="gaussian", kernel_px=9, sigma=0.2), SETUP)
    assert np.array_equal(blurred_by_stage(stage, image),
                          cv2.GaussianBlur(image, (9, 9), 0.2))


def test_float_images_keep_the_kernel_asked_for() -> None:
    stage = Blur(BlurParams(kind="gaussian", kernel_px=9, sigma=1.0), SETUP)
    image = np.random.default_rng(3).random((30, 40, 3), np.float32)
    assert stage.gaussian_px(image) == 9
