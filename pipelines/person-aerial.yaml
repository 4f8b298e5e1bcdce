# People seen from a drone are a few dozen pixels tall: shrunk whole to the network's 416 px
# input they vanish. YOLOX-Nano runs on the whole frame and on 3x3 overlapping slices; the
# detections are mapped back and merged across slice borders (a box cut by an interior slice
# edge joins the rest of its person, or is dropped), at ten forward passes a frame. Get the
# model with `aerovis models fetch yolox-nano`; `pip install 'aerovis[onnxruntime]'` makes it
# about 4x faster.
version: 1
name: person-aerial
description: People in drone frames, YOLOX-Nano on the whole frame plus 3x3 merged slices.
stages:
  - dnn_detect:
      profile: yolox-nano-coco
      classes: [person]
      confidence: 0.4
      tiles: 3x3
      overlap: 0.2
      whole_frame: true
      merge: ios
      merge_threshold: 0.6
      min_box_px: 8
      proceed: true
