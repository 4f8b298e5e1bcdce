# The default pipeline of `aerovis detect`: seed 000's red obstacle, made to hold in the field.
#   normalize_light   undoes the frame's colour cast, haze and exposure (one lookup table);
#   hsv_hysteresis    starts regions at clearly red pixels and grows them into reddish
#                     neighbours, so a shaded or blurred edge stays and orange, skin or brick
#                     with a few red-looking pixels does not become an obstacle;
#   enclosing_circle  the size rule follows the frame: radius above 0.25 % of the width
#                     (3.2 px at 1280x720) instead of the seed's fixed 10 px.
# benchmarks/field_accuracy.py measures it against red-obstacle-paper under field conditions.
version: 1
name: red-obstacle
description: Default red-obstacle detector, robust to colour casts, haze, exposure and distance.
stages:
  - normalize_light: {}
  - hsv_hysteresis:
      strong: [[[168, 170, 110], [3, 255, 255]]]
      weak: [[[165, 100, 40], [7, 255, 255]]]
      min_strong_px: 4
      min_strong_share: 0.4
      max_grow_px: 4
  - contours: {retrieval: external, keep: largest}
  - enclosing_circle: {min_radius_of_width: 0.0025, center: centroid}
  - emit: {label: obstacle}
