# The default pipeline of `aerovis detect`: seed 000's red obstacle, made to hold in the field.
#   normalize_light   undoes the frame's colour cast, haze and exposure (one lookup table);
#                     a wall blown out to white votes for neutral light, a black point that
#                     is only a dark surface (under 8 % of the white) is not removed, and
#                     haze is removed in the airlight's colour (that of the darkest pixels:
#                     bluish or warm, never much greener or more magenta than daylight, so a
#                     lawn does not tint it), with its transmission t passed on;
#   hsv_hysteresis    starts regions at clearly red pixels (saturation 160 and up, value 90
#                     and up, hue within -10..+3 of red) and grows them into reddish
#                     neighbours (at most 4 px), so a shaded or blurred edge stays, and drops
#                     regions less than 40 % clearly red (brick, wood, skin, pink), under
#                     haze up to 50 % (at t 0.5 or less: dehazing stretched the noise);
#   morphology        a 3x3 opening removes one-pixel seams that compression leaves between
#                     pink and gray;
#   contours          every region, so a fragment cannot push the obstacle out;
#   enclosing_circle  the size rule follows the frame: radius above 0.25 % of the width
#                     (3.2 px at 1280x720) instead of the seed's fixed 10 px;
#   uniform_regions   under haze, drops regions whose surface is textured (mortar joints, wood
#                     grain: fine detail above 12 % of their brightness) where paint is
#                     uniform: dehazing turns a deep red brick patch as red as the paint;
#   solid_regions     drops regions filling less than 35 % of their enclosing circle (seams,
#                     slivers of salmon or pink patches, bricks lit up by dehazing) and, under
#                     haze, regions under 40 x (1/t^2 - 1) px (a single brick: 160 px at
#                     t 0.45, nothing when clear), then keeps the largest.
# benchmarks/field_accuracy.py measures it against red-obstacle-paper under field conditions.
version: 1
name: red-obstacle
description: Default red-obstacle detector, robust to colour casts, haze, exposure and distance.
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
  - solid_regions: {min_circle_fill: 0.35, haze_area_px: 40, keep: largest}
  - emit: {label: obstacle}
  # What the obstacle does, after the detection stages above (which this part leaves as it
  # finds them: every detection is still reported, `track_id` null until 3 hits): a track id,
  # time to contact, steering offsets, and appeared / approach / cleared events.
  - track: {min_hits: 3, max_age_frames: 15}
  - time_to_contact: {window_s: 1.0}
  - steering: {}
  - events:
      rules:
        - {event: appeared, label: obstacle, for_frames: 3}
        - {event: approach, label: obstacle, ttc_s_below: 2.0, for_frames: 3}
        - {event: cleared, label: obstacle, for_s: 0.5}
