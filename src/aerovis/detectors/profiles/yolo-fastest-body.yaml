name: yolo-fastest-body
description: Yolo-Fastest 1.1, person only (Darknet, 320x320, about 1.2 MB).
format: darknet
model: yolo-fastest-1.1_body.weights
config: yolo-fastest-1.1_body.cfg
input_size: [320, 320]
scale: 0.00392156862745098
swap_rb: true
decoder: yolo
classes: [person]
source: "Yolo-Fastest 1.1 (dog-qiuqiu/Yolo-Fastest ModelZoo); point `model:` and `config:` at the files"
