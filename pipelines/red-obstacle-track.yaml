# Red obstacles with identities, motion and decisions: today's red-obstacle stages (every
# region kept, not only the largest), then tracks, time to contact, steering offsets and
# events. `aerovis detect flight.mp4 -p red-obstacle-track --events-only` prints only what
# changed; add `--out mavlink:udpout:HOST:PORT --mavlink-target obstacle` for a flight
# controller.
version: 1
name: red-obstacle-track
description: Red obstacles with track ids, ttc_s, offsets and appeared/approach/cleared events.
stages:
  - hsv_mask:
      ranges:
        - [[0, 100, 20], [5, 255, 255]]
        - [[175, 100, 20], [179, 255, 255]]
  - morphology: {op: erode, kernel_px: 3, iterations: 2}
  - morphology: {op: dilate, kernel_px: 3, iterations: 2}
  - contours: {retrieval: external, keep: all}
  - enclosing_circle: {min_radius_px: 10, center: centroid}
  - emit: {label: obstacle}
  - track: {min_hits: 3, max_age_frames: 15}
  - time_to_contact: {window_s: 1.0}
  - steering: {}
  - events:
      rules:
        - {event: appeared, label: obstacle, for_frames: 3}
        - {event: approach, label: obstacle, ttc_s_below: 2.0, for_frames: 3}
        - {event: cleared, label: obstacle, for_s: 0.5}
