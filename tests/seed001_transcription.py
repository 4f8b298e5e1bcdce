"""Seed 001's entry-point detector (appendix B.1, `getContours` and its caller), transcribed
with the trackbars replaced by their defaults (Thresh_1 172, Thresh_2 30, Area 7000) and the
drawing replaced by returned values. Kept literal on purpose: the paper pipeline is tested
against it."""

from __future__ import annotations

import cv2
import numpy as np


def seed_get_contours(img: np.ndarray) -> list[tuple[str, tuple[int, int], float]]:
    """(label, centre, area in px) of every entry point, in findContours order."""
    blur_img = cv2.GaussianBlur(img, (9, 9), 1)
    gray_img = cv2.cvtColor(blur_img, cv2.COLOR_BGR2GRAY)
    canny_img = cv2.Canny(gray_img, 172, 30)
    kernel = np.ones((5, 5))
    dilated_img = cv2.dilate(canny_img, kernel, iterations=1)
    contours, _unused = cv2.findContours(dilated_img, cv2.RETR_EXTERNAL,
                                         cv2.CHAIN_APPROX_SIMPLE)
    found = []
    for cnt in contours:
        area = cv2.contourArea(cnt)
        areamin = 7000
        if area > areamin:
            perimeter = cv2.arcLength(cnt, True)
            shape_approximation = cv2.approxPolyDP(cnt, 0.01 * perimeter, True)
            x, y, w, h = cv2.boundingRect(shape_approximation)
            centre = (x + int(w / 2), y + int(h / 2))
            if len(shape_approximation) >= 4 and len(shape_approximation) <= 5:
                found.append(("window", centre, area))
            else:
                found.append(("hole", centre, area))
    return found
