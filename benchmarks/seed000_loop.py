"""Seed 000's per-frame work as a hand-written OpenCV script does it: the reference that the
red-pipeline benchmarks time aerovis against.

Two HSV ranges for red (hue wraps at 180), two erosions and two dilations with OpenCV's
default 3x3 kernel, external contours, the largest one's enclosing circle and moments. Each
benchmark wraps it in its own loop (decoding with `VideoCapture`, frames in memory, drawing
and encoding), so that what differs between them is only what they say they measure.
"""

from __future__ import annotations

import cv2
import numpy as np

#: Seed 000's two red ranges: (lower, upper) in OpenCV's 8-bit HSV.
RED_RANGES = (
    (np.array([0, 100, 20], np.uint8), np.array([5, 255, 255], np.uint8)),
    (np.array([175, 100, 20], np.uint8), np.array([179, 255, 255], np.uint8)),
)


def red_mask(image: np.ndarray) -> np.ndarray:
    """The seed's mask of a BGR frame: both red ranges, eroded and dilated twice."""
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
    (lower, upper), (lower1, upper1) = RED_RANGES
    mask = cv2.add(cv2.inRange(hsv, lower, upper), cv2.inRange(hsv, lower1, upper1))
    return cv2.dilate(cv2.erode(mask, None, iterations=2), None, iterations=2)


def largest_red(image: np.ndarray) -> np.ndarray | None:
    """The seed's callback: the largest red outline (its circle and moments computed, as the
    seed does), or None when the frame has no red."""
    contours = cv2.findContours(red_mask(image), cv2.RETR_EXTERNAL,
                                cv2.CHAIN_APPROX_SIMPLE)[-2]
    if not contours:
        return None
    largest = max(contours, key=cv2.contourArea)
    cv2.minEnclosingCircle(largest)
    cv2.moments(largest)
    return largest
