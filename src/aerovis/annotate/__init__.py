"""Drawing what aerovis saw: overlays on frames, saved detections drawn again, output checks."""
