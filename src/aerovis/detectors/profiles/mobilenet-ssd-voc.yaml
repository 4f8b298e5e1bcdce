name: mobilenet-ssd-voc
description: Seed 001's SSD-MobileNet (Caffe, chuanqi305), 20 VOC classes, person = 15.
format: caffe
model: MobileNetSSD_deploy.caffemodel
config: MobileNetSSD_deploy.prototxt
input_size: [300, 300]
scale: 0.007843
mean: [127.5, 127.5, 127.5]
swap_rb: false
decoder: ssd
classes: [background, aeroplane, bicycle, bird, boat, bottle, bus, car, cat, chair, cow,
          diningtable, dog, horse, motorbike, person, pottedplant, sheep, sofa, train, tvmonitor]
source: "chuanqi305/MobileNet-SSD (MobileNetSSD_deploy.prototxt and .caffemodel); put them in a folder on AEROVIS_MODELS, or point `model:` and `config:` at them"
