# Seed 001, appendix B.1 ("Shapes from webcam.py"), parameter for parameter: Gaussian blur
# 9x9 with sigma 1, grayscale, Canny with thresholds 172 and 30, dilation with a 5x5 kernel
# once, external contours above 7000 px, approxPolyDP with epsilon 0.01 of the perimeter and
# the bounding box of that polygon, whose centre is the entry point's centre; 4 or 5
# vertices make a window, anything else a hole.
version: 1
name: entry-points-paper
description: Seed 001's window and hole detector with its exact parameters.
stages:
  - blur: {kind: gaussian, kernel_px: 9, sigma: 1}
  - gray
  - canny: {threshold1: 172, threshold2: 30}
  - morphology: {op: dilate, kernel_px: 5, iterations: 1, on: edges}
  - contours: {on: edges, retrieval: external, min_area_px: 7000}
  - polygon: {epsilon_fraction: 0.01, center: bbox}
  - classify:
      rules:
        - {label: window, vertices: [4, 5]}
      default: hole
  - emit: {label: entry}
