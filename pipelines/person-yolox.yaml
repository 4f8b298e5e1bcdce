# People with YOLOX-Nano (Megvii, COCO, Apache-2.0) on the whole frame, letterboxed to 416 px.
# Get the model once with `aerovis models fetch yolox-nano` (or `aerovis models install
# yolox-nano FILE`); it runs on onnxruntime when `pip install 'aerovis[onnxruntime]'` is
# installed (about 4x faster), else on OpenCV's DNN module.
version: 1
name: person-yolox
description: People with YOLOX-Nano on the whole frame (aerovis models fetch yolox-nano).
stages:
  - dnn_detect:
      profile: yolox-nano-coco
      classes: [person]
      confidence: 0.5
      nms_iou: 0.45
      proceed: true
