name: yolox-nano-coco
description: YOLOX-Nano (Megvii, Apache-2.0), 80 COCO classes, 416x416 letterbox; 3.7 MB.
format: onnx
model: yolox_nano.onnx
config: null
input_size: [416, 416]
scale: 1.0
mean: [0, 0, 0]
swap_rb: false
resize: letterbox
pad_value: 114
decoder: yolox
classes: [person, bicycle, car, motorbike, aeroplane, bus, train, truck, boat, traffic light, fire hydrant, stop sign, parking meter, bench, bird, cat, dog, horse, sheep, cow, elephant, bear, zebra, giraffe, backpack, umbrella, handbag, tie, suitcase, frisbee, skis, snowboard, sports ball, kite, baseball bat, baseball glove, skateboard, surfboard, tennis racket, bottle, wine glass, cup, fork, knife, spoon, bowl, banana, apple, sandwich, orange, broccoli, carrot, hot dog, pizza, donut, cake, chair, sofa, pottedplant, bed, diningtable, toilet, tvmonitor, laptop, mouse, remote, keyboard, cell phone, microwave, oven, toaster, sink, refrigerator, book, clock, vase, scissors, teddy bear, hair drier, toothbrush]
source: "Megvii's YOLOX release 0.1.1rc0 (yolox_nano.onnx, Apache-2.0)"
download:
  name: yolox-nano
  url: https://github.com/Megvii-BaseDetection/YOLOX/releases/download/0.1.1rc0/yolox_nano.onnx
  sha256: c789161ed43c8269fcd4e67c67eeeb4e80c622da2eb296a20bc6007bd18a0b7d
  size_bytes: 3659407
