"""Refuse a network whose outputs its decoder does not read, before any frame is seen."""

from __future__ import annotations

import cv2
import numpy as np

from aerovis.detectors.decoders import DECODERS, OutputMismatch
from aerovis.detectors.net import Network
from aerovis.detectors.preprocess import prepare
from aerovis.detectors.profile import ModelProfile


def output_problem(network: Network, profile: ModelProfile) -> str | None:
    """Why the profile's decoder cannot read the network's outputs on a blank input, or
    None when it can."""
    width, height = profile.input_size
    prepared = prepare(np.zeros((height, width, 3), np.uint8), profile)
    try:
        outputs = network.run(prepared.blob)
        DECODERS[profile.decoder](outputs, (width, height), (width, height), 1.0)
    except OutputMismatch as exc:
        return f"the {profile.decoder} decoder does not understand its outputs: {exc}"
    except (cv2.error, RuntimeError, ValueError) as exc:
        lines = str(exc).strip().splitlines()
        return f"it fails on a test input: {lines[-1] if lines else type(exc).__name__}"
    return None
