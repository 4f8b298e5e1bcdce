# People seen from the air are a few dozen pixels tall: shrunk whole to the network's 300 px
# input they vanish. Overlapping 3x3 tiles, merged by non-maximum suppression, keep them
# large enough, at nine forward passes a frame.
version: 1
name: person-aerial
description: People in aerial frames, with 3x3 overlapping tiles merged by NMS.
stages:
  - dnn_detect:
      profile: ssdlite-person
      classes: [person]
      confidence: 0.3
      tiles: 3x3
      overlap: 0.2
      proceed: true
