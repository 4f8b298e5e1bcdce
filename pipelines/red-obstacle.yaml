# The default pipeline of `aerovis detect`. For now it is the same algorithm as
# red-obstacle-paper.yaml (seed 000); tuning for field lighting comes later.
version: 1
name: red-obstacle
description: Default red-obstacle detector (for now seed 000's algorithm and parameters).
stages:
  - hsv_mask:
      ranges:
        - [[0, 100, 20], [5, 255, 255]]
        - [[175, 100, 20], [179, 255, 255]]
  - morphology: {op: erode, kernel_px: 3, iterations: 2}
  - morphology: {op: dilate, kernel_px: 3, iterations: 2}
  - contours: {retrieval: external, keep: largest}
  - enclosing_circle: {min_radius_px: 10, center: centroid}
  - emit: {label: obstacle}
