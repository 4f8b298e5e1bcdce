# People seen from a drone are a few dozen pixels tall: shrunk whole to the network's 416 px
# input they vanish. YOLOX-Nano runs on the whole frame and on overlapping slices sized so that
# a 30 px person keeps about its size at the network input (390 px slices: 12 of them on a
# 1280x720 frame, 24 on 1920x1080); detections are mapped back and merged across slice
# borders (a box cut by an interior slice edge joins the rest of its person, or is dropped).
# Get the model with `aerovis models fetch yolox-nano`; `pip install 'aerovis[onnxruntime]'`
# makes it about 4x faster. For people larger in the frame, raise min_person_px: fewer slices.
version: 1
name: person-aerial
description: People in drone frames, YOLOX-Nano on the whole frame plus merged slices.
stages:
  - dnn_detect:
      profile: yolox-nano-coco
      classes: [person]
      confidence: 0.4
      min_person_px: 30
      overlap: 0.2
      whole_frame: true
      merge: ios
      merge_threshold: 0.6
      min_box_px: 8
      proceed: true
