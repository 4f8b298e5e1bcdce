# Every red obstacle in view, with identities, motion and decisions: the detection stages of
# the default `red-obstacle` (tests/test_shipped_tracks.py checks that they stay the same),
# keeping every region instead of only the largest, then the default's tracks, time to
# contact, steering offsets and events. `aerovis detect flight.mp4 -p red-obstacle-track
# --events-only` prints only what changed; add `--out mavlink:udpout:HOST:PORT
# --mavlink-target obstacle` for a flight controller.
version: 1
name: red-obstacle-track
description: Every red obstacle (default detection, all regions) with track ids, ttc_s, offsets and events.
stages:
  - normalize_light: {black_colour: darkest}
  - hsv_hysteresis:
      strong: [[[170, 160, 90], [3, 255, 255]]]
      weak: [[[165, 100, 40], [7, 255, 255]]]
      min_strong_px: 4
      min_strong_share: 0.4
      haze_strong_share: 0.5
      max_grow_px: 4
  - morphology: {op: open, kernel_px: 3, iterations: 1}
  - contours: {retrieval: external, keep: all}
  - enclosing_circle: {min_radius_of_width: 0.0025, center: centroid}
  - uniform_regions: {max_detail: 0.12, when: haze}
  - solid_regions: {min_circle_fill: 0.35, haze_area_px: 40, keep: all}
  - emit: {label: obstacle}
  - track: {min_hits: 3, max_age_frames: 15}
  - time_to_contact: {window_s: 1.0}
  - steering: {}
  - events:
      rules:
        - {event: appeared, label: obstacle, for_frames: 3}
        - {event: approach, label: obstacle, ttc_s_below: 2.0, for_frames: 3}
        - {event: cleared, label: obstacle, for_s: 0.5}
