"""Turn a frame (or a slice of one) into a network's input blob.

`stretch` resizes the frame to the input size, as SSD models were trained. `letterbox` keeps
the aspect ratio and pads the bottom and right with grey, as YOLOX and most recent detectors
were trained: on a wide drone frame a stretched input squeezes people by a third. Either way
the blob stands for a known frame-pixel area (`covers`), which is what the decoders scale to.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from aerovis.detectors.profile import ModelProfile


@dataclass(frozen=True, slots=True)
class Prepared:
    """A network input and the size, in frame pixels, that the whole input stands for."""

    blob: np.ndarray
    covers: tuple[float, float]


def prepare(image: np.ndarray, profile: ModelProfile) -> Prepared:
    """The input blob of `image` for `profile` (scale, mean, channel order, resize mode)."""
    width, height = profile.input_size
    frame_h, frame_w = image.shape[:2]
    if profile.resize == "stretch":
        blob = cv2.dnn.blobFromImage(image, profile.scale, (width, height), profile.mean,
                                     swapRB=profile.swap_rb, crop=False)
        return Prepared(blob, (float(frame_w), float(frame_h)))
    ratio = min(width / frame_w, height / frame_h)
    new_w, new_h = max(1, round(frame_w * ratio)), max(1, round(frame_h * ratio))
    canvas = np.full((height, width, 3), profile.pad_value, np.uint8)
    canvas[:new_h, :new_w] = cv2.resize(image, (new_w, new_h), interpolation=cv2.INTER_LINEAR)
    blob = cv2.dnn.blobFromImage(canvas, profile.scale, (width, height), profile.mean,
                                 swapRB=profile.swap_rb, crop=False)
    return Prepared(blob, (width / ratio, height / ratio))
