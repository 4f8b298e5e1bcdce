"""Scoring detections against truth: records, source correspondence, matching, metrics, gates."""
