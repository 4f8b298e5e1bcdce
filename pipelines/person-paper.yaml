# Seed 001's person detector exactly as its script runs it (appendix A): chuanqi305's Caffe
# SSD-MobileNet, the frame resized to 315x315, scaled by 0.007843 with 115.15 subtracted from
# the first (blue) channel only, detections of class `person` above 0.2, no further
# suppression. For your own copy of MobileNetSSD_deploy.prototxt and .caffemodel: put both in
# a folder on AEROVIS_MODELS (or override `model:` and `config:` in a copy of this file).
# The `mobilenet-ssd-voc` profile feeds the same network correctly (mean 127.5 on every channel).
version: 1
name: person-paper
description: Seed 001's literal Caffe SSD-MobileNet preprocessing, for your own chuanqi305 files.
stages:
  - dnn_detect:
      profile: mobilenet-ssd-voc-paper
      classes: [person]
      confidence: 0.2
      nms_iou: 1.0
      proceed: true
