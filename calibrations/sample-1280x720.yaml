version: 1
kind: aerovis-calibration
image_size:
- 1280
- 720
fx_px: 900.4707829058281
fy_px: 900.4707829058281
cx_px: null
cy_px: null
dist_coeffs: null
camera: sample
source:
  method: reference-object
  area_px: 178386.5
  area_m2: 0.22
  distance_m: 1.0
  image: samples/facades/calibration-type1-1m.jpg
  pipeline: entry-points
  bbox:
  - 459
  - 111
  - 361
  - 497
