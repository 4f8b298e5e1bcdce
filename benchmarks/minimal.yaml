# Next to no work, for benchmarks/stream_latency.py: a mask of one exact colour that the clip
# does not have, no regions, empty records. aerovis's latency over the bare receiver with it
# is the live machinery's (reader thread, hand-over, frame record, JSON line) rather than
# the work of a real pipeline.
version: 1
name: minimal
stages:
  - hsv_mask: {ranges: [[[90, 255, 255], [90, 255, 255]]]}
  - contours: {}
  - emit: {label: none}
