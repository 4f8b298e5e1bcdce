# A deliberately slow pipeline for benchmarks/stream_latency.py: a large median blur costs
# more than a 30 frames/s stream allows, so the live policy has to drop frames.
version: 1
name: slow
stages:
  - blur: {kind: median, kernel_px: 31}
  - hsv_mask: {ranges: [[[0, 100, 20], [5, 255, 255]], [[175, 100, 20], [179, 255, 255]]]}
  - contours: {keep: largest}
  - emit: {label: obstacle}
