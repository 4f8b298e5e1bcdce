"""aerovis: drone-camera vision pipelines declared in YAML, writing one JSON line per frame."""

__version__ = "0.1.0"
