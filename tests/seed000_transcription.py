"""Seed 000's `callback`, transcribed as it stands in the report (section 3.3), minus ROS.

Kept apart from aerovis's own code on purpose: the paper pipeline is tested against this, so
it must stay a literal copy of the report's steps, including its choices (`cv2.add` of the two
masks, `None` kernels, `max` by contour area, truncating `int()` centroids, `radius > 10`).
The report's `else` branch publishes negative coordinates; here that is `None`.
"""

from __future__ import annotations

import cv2
import numpy as np


def seed_callback(cv_image: np.ndarray) -> tuple[int, int, float] | None:
    """(b, a, radius) as the report's node would publish and draw them, or None."""
    lower = np.array([0, 100, 20], np.uint8)
    upper = np.array([5, 255, 255], np.uint8)
    lower1 = np.array([175, 100, 20], np.uint8)
    upper1 = np.array([179, 255, 255], np.uint8)
    hsv = cv2.cvtColor(cv_image, cv2.COLOR_BGR2HSV)
    mask1 = cv2.inRange(hsv, lower, upper)
    mask2 = cv2.inRange(hsv, lower1, upper1)
    mask = cv2.add(mask1, mask2)
    mask = cv2.erode(mask, None, iterations=2)
    mask = cv2.dilate(mask, None, iterations=2)
    cnts = cv2.findContours(mask.copy(), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)[-2]
    if len(cnts) > 0:
        c = max(cnts, key=cv2.contourArea)
        ((_x, _y), radius) = cv2.minEnclosingCircle(c)
        m = cv2.moments(c)
        a = int(m["m01"] / m["m00"])
        b = int(m["m10"] / m["m00"])
        if radius > 10:
            return b, a, radius
    return None
