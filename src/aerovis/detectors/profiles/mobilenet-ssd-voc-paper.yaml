name: mobilenet-ssd-voc-paper
description: Seed 001's SSD-MobileNet fed literally as its script does (315x315, mean 115.15 on the first channel only).
format: caffe
model: MobileNetSSD_deploy.caffemodel
config: MobileNetSSD_deploy.prototxt
# The report's blobFromImage(cv2.resize(frame, (315, 315)), 0.007843, (315, 315), 115.15): a
# bare number as the mean is one channel's, so only blue loses 115.15; green and red keep
# their 0..255 range (x 0.007843). `mobilenet-ssd-voc` feeds the network as it was trained.
input_size: [315, 315]
scale: 0.007843
mean: [115.15, 0, 0]
swap_rb: false
decoder: ssd
classes: [background, aeroplane, bicycle, bird, boat, bottle, bus, car, cat, chair, cow,
          diningtable, dog, horse, motorbike, person, pottedplant, sheep, sofa, train, tvmonitor]
source: "chuanqi305/MobileNet-SSD (MobileNetSSD_deploy.prototxt and .caffemodel); put them in a folder on AEROVIS_MODELS, or point `model:` and `config:` at them"
