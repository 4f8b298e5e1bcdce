name: yolo-fastest-coco
description: Yolo-Fastest 1.1, 80 COCO classes (Darknet, 320x320, about 1.4 MB).
format: darknet
model: yolo-fastest-1.1.weights
config: yolo-fastest-1.1.cfg
input_size: [320, 320]
scale: 0.00392156862745098
swap_rb: true
decoder: yolo
classes: [person, bicycle, car, motorbike, aeroplane, bus, train, truck, boat, traffic light, fire hydrant, stop sign, parking meter, bench, bird, cat, dog, horse, sheep, cow, elephant, bear, zebra, giraffe, backpack, umbrella, handbag, tie, suitcase, frisbee, skis, snowboard, sports ball, kite, baseball bat, baseball glove, skateboard, surfboard, tennis racket, bottle, wine glass, cup, fork, knife, spoon, bowl, banana, apple, sandwich, orange, broccoli, carrot, hot dog, pizza, donut, cake, chair, sofa, pottedplant, bed, diningtable, toilet, tvmonitor, laptop, mouse, remote, keyboard, cell phone, microwave, oven, toaster, sink, refrigerator, book, clock, vase, scissors, teddy bear, hair drier, toothbrush]
source: "Yolo-Fastest 1.1 (dog-qiuqiu/Yolo-Fastest ModelZoo); point `model:` and `config:` at the files"
