# Entry points (windows and holes) on a wall, robust to textured walls and far, small
# openings. Openings are found as regions much darker (glass, interiors) or brighter (white
# frames) than the wall itself, relative to the frame's own brightness (factors, so a dark or
# bright exposure passes the same pixels), instead of from edges, which a brick wall is full
# of. A closing joins frame, mullions and panes into one region where the mask holds them;
# where it holds only the panes, merge_panes joins them and frame_edges grows the outline from
# the glass to the outer edge of the frame, so a window is one detection the size of its
# opening.
version: 1
name: entry-points
description: Windows and holes on plain or brick walls; metric area with a calibration.
stages:
  - blur: {kind: median, kernel_px: 5}
  - gray
  - intensity_mask:
      # Glass that haze lifted above the dark threshold still stands out from a smooth wall
      # around it (local); a dark brick does not stand out from the bricks around it.
      dark: {percentile: 25, factor: 0.6, weak_factor: 0.85, local: {}}
      bright: {percentile: 95, offset: 0, factor: 1.1, weak_factor: 1.04}
  # Glass reflecting sky is as bright as red brick in gray but lacks its colour: pixels far
  # from the wall's own chromaticity join the mask (nothing changes on a grey wall).
  - wall_colour_mask: {max_wall_share: 0.5, min_wall_chroma: 0.03, open_px: 7}
  - morphology: {op: close, kernel_px: 7, shape: rect, iterations: 1}
  - morphology: {op: open, kernel_px: 5, shape: rect, iterations: 1}
  - contours: {retrieval: external, min_area_px: 800}
  # Panes split by bars the mask missed become one window (small panes are kept until then;
  # a pane a dark brick touched is opened back to its rectangle first, and a ragged pane
  # inside the box of the others joins them, as do panes inside the box of a ragged region
  # the mask made of the others); its outline then grows from the glass to the
  # outer edge of its frame where the frame is not already in the mask. A region that took
  # only part of its frame (the darker lower half) is filled to its hull; one that holds its
  # frame is not grown beyond it, and a course of bricks rougher than the wall beyond is no
  # frame. A ragged region that took bricks along its frame moves in to the frame's edge.
  # Panes of one window span the same length along the bar between them (a small window
  # centred under a wide one lines up with it on its own side only). Two panes whose frames
  # the search found overlapping across a bar (a bar as dark as the wall) are one window.
  # Glass a reflection took a bite out of (too ragged for a window) is its window when a
  # frame shows beyond all four sides of its rectangle. A region that holds its frame in
  # notches (some down to the glass) reads its edge farther out on a smooth wall, to the
  # frame's last step, so its sides stay straight (the wall's yaw is read from them); a side
  # of it takes a frame of the same width and colour found beyond it. A strip of wall between
  # two windows has the colour of the wall beside them in its own rows (3 levels), however
  # the light falls across the wall: no bar. Panes merged with part of their frame are
  # their rectangle.
  - merge_panes: {min_area_px: 1500, trim_fraction: 0.25, min_span_share: 0.7, min_side_contrast_levels: 3}
  - frame_edges: {max_texture_ratio: 1.0, min_hull_fill: 0.85, max_leak_fraction: 0.15, min_bitten_frame_sides: 4}
  # A hole's lit broken sides are about as bright as brick, so the mask stops at the dark
  # room: smooth patches around a ragged region that share much of their border with it
  # (the sides, not a brick or the joints beyond) join it; specks inside a side do not count
  # as its border. A spur the mask ran along a mortar joint (thinner than 5 % of the
  # region's box) is opened away first, so the bricks beside it are not taken as sides.
  - hole_rims: {reach_fraction: 0.25, edge_fraction: 0.055, min_shared_fraction: 0.3, open_px: 5, spur_fraction: 0.05}
  - polygon: {epsilon_fraction: 0.02, hull: false}
  # A window whose mask took a strip of brick or joint along its frame is ragged, but its
  # core (the region opened by a fifth of its shorter side) is still a rectangle.
  - classify:
      rules:
        - {label: window, vertices: [4, 5], min_rectangularity: 0.85}
        - {label: window, vertices: [4, 5], min_rectangularity: 0.9, open_fraction: 0.2}
      default: hole
  # With --calibration (and --distance or --distance-log): area_m2, width_m, height_m, and
  # whether a 0.30 x 0.15 m drone passes with 5 cm to spare on every side. The wall's yaw is
  # estimated from the windows' horizontal edges, so a turned wall is measured on its plane.
  - metric_area:
      optional: true
      estimate_yaw_from: window
      yaw_lines_min_fraction: 0.15
      drone: {width_m: 0.30, height_m: 0.15, margin_m: 0.05}
      # Nothing under 0.2 m across is an entry for a drone: what is, in pixels, a far window
      # but in metres a brick (0.065 m tall) or two courses the colour mask took for glass.
      min_side_m: 0.2
  - emit: {label: entry}
