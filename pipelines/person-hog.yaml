# Seed 001's weaker alternative: OpenCV's HOG + linear SVM people detector. Needs no model
# file; the report measured about 5 frames/s and misses postures other than standing.
version: 1
name: person-hog
description: People with OpenCV's HOG + linear SVM detector (no model file).
stages:
  - hog_detect: {confidence: 0.5, proceed: true}
