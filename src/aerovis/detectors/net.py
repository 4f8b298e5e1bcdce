"""Load a profile's network with OpenCV's DNN module and run it on an image."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from aerovis.detectors.darknet_check import mismatch as darknet_mismatch
from aerovis.detectors.profile import ModelProfile, resolve_file
from aerovis.errors import PipelineError


def load_net(profile: ModelProfile, base_dir: Path, model: str | None = None,
             config: str | None = None) -> cv2.dnn.Net:
    """The network of `profile` (with its files possibly overridden by the stage)."""
    model_path = resolve_file(model or profile.model, base_dir, profile, "model file")
    config_ref = config or profile.config
    config_path = resolve_file(config_ref, base_dir, profile, "config file") if config_ref \
        else None
    try:
        if profile.format == "caffe":
            net = cv2.dnn.readNetFromCaffe(str(_required(config_path, profile)), str(model_path))
        elif profile.format == "darknet":
            cfg = _required(config_path, profile)
            problem = darknet_mismatch(cfg, model_path)
            if problem:
                raise PipelineError(f"{profile.name}: the cfg and the weights do not match: "
                                    f"{problem}", "use the .weights trained with this .cfg")
            net = cv2.dnn.readNetFromDarknet(str(cfg), str(model_path))
        elif profile.format == "onnx":
            net = cv2.dnn.readNetFromONNX(str(model_path))
        else:
            if config_path is None:
                from aerovis.detectors.tf_ssd_graph import ssd_text_graph

                try:
                    config_path = ssd_text_graph(model_path)
                except ValueError as exc:
                    raise PipelineError(str(exc)) from None
                except OSError as exc:
                    raise PipelineError(
                        f"cannot cache the text graph of {model_path}: {exc.strerror}",
                        "set XDG_CACHE_HOME to a writable folder",
                    ) from None
            net = cv2.dnn.readNetFromTensorflow(str(model_path), str(config_path))
    except cv2.error as exc:
        reason = str(exc).strip().splitlines()[-1]
        raise PipelineError(
            f"OpenCV cannot load {profile.name} from {model_path}"
            + (f" and {config_path}" if config_path else "") + f": {reason}",
            "check that the weights belong to this config (same architecture and version)",
        ) from None
    if net.empty():
        raise PipelineError(f"OpenCV loaded an empty network from {model_path}")
    return net


def _required(path: Path | None, profile: ModelProfile) -> Path:
    if path is None:
        raise PipelineError(f"{profile.name}: a {profile.format} model needs a config file",
                            "set `config:` in the profile or the stage")
    return path


def forward(net: cv2.dnn.Net, image: np.ndarray, profile: ModelProfile) -> Sequence[np.ndarray]:
    """Outputs of one forward pass over `image` (resized to the input size)."""
    blob = cv2.dnn.blobFromImage(image, profile.scale, tuple(profile.input_size),
                                 tuple(profile.mean), swapRB=profile.swap_rb, crop=False)
    net.setInput(blob)
    return net.forward(net.getUnconnectedOutLayersNames())
