# Seed 000's red-obstacle callback, parameter for parameter:
#   two red HSV ranges added into one mask, erode and dilate twice with OpenCV's default 3x3
#   kernel (`None`), external contours, the largest one, its minimum enclosing circle, the
#   moments centroid as the obstacle's centre, and the obstacle shown only when radius > 10 px.
version: 1
name: red-obstacle-paper
description: Seed 000's red-obstacle detector with its exact parameters.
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
