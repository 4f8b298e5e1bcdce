# People seen from a drone are a few dozen pixels tall: shrunk whole to the network's 416 px
# input they vanish. YOLOX-Nano runs on the whole frame and on overlapping slices sized so that
# a min_person_px person is person_input_px tall at the network input (30 -> 32 px: 390 px
# slices, 12 of them on a 1280x720 frame, 24 on 1920x1080); detections are mapped back and
# merged across slice borders (a box cut by an interior slice edge joins the rest of its
# person, or is dropped). person_input_px 32 and confidence 0.4 are the best drone recall at
# precision >= 0.8 with no false person on pictures without people (benchmarks/README.md);
# person_input_px: 48 finds more small people (87 % instead of 75 % of 30-50 px pedestrians)
# with twice the slices and a few false persons on empty drone frames.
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
      person_input_px: 32
      overlap: 0.2
      whole_frame: true
      merge: ios
      merge_threshold: 0.6
      min_box_px: 8
      proceed: true
