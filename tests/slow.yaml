# A deliberately slow pipeline for the live-policy test: a large median blur costs tens of
# milliseconds a frame at 1280x720, slower than a 30 frames/s stream.
version: 1
name: slow
stages:
  - blur: {kind: median, kernel_px: 31}
  - hsv_mask: {ranges: [[[0, 100, 20], [5, 255, 255]], [[175, 100, 20], [179, 255, 255]]]}
  - contours: {keep: largest}
  - emit: {label: obstacle}
