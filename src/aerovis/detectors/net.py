"""Load a profile's network (OpenCV's DNN module, or onnxruntime for ONNX) and run it.

Both backends take the same blob and return the same outputs, so the decoders do not care
which ran. Loading happens with the process's stderr captured: OpenCV and protobuf print
C++ log lines when a file is not what it should be, and the user should see one line from
aerovis instead.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Literal, Protocol

import cv2
import numpy as np

from aerovis.detectors.caffe_check import mismatch as caffe_mismatch
from aerovis.detectors.darknet_check import mismatch as darknet_mismatch
from aerovis.detectors.file_kind import not_a_model
from aerovis.detectors.preprocess import prepare
from aerovis.detectors.profile import ModelProfile, resolve_file
from aerovis.errors import PipelineError

Backend = Literal["auto", "opencv", "onnxruntime"]
ONNXRUNTIME_INSTALL = "pip install 'aerovis[onnxruntime]'"


class Network(Protocol):
    """A loaded detector: one blob in, its raw outputs out."""

    def run(self, blob: np.ndarray) -> Sequence[np.ndarray]: ...


class OpenCvNetwork:
    """A network run by OpenCV's DNN module."""

    def __init__(self, net: cv2.dnn.Net) -> None:
        self._net = net
        self._outputs = net.getUnconnectedOutLayersNames()

    def run(self, blob: np.ndarray) -> Sequence[np.ndarray]:
        self._net.setInput(blob)
        return self._net.forward(self._outputs)


class OnnxRuntimeNetwork:
    """An ONNX model run by onnxruntime on the CPU.

    Its worker threads sleep between passes instead of spinning: on a 2-core machine shared
    with other work (load average 6-10), spinning threads took a YOLOX-Nano pass from about
    21 ms to 42-44 ms, because they compete for the cores they wait on.
    """

    def __init__(self, path: Path) -> None:
        try:
            import onnxruntime
        except ImportError:
            raise PipelineError("backend onnxruntime needs the onnxruntime package",
                                f"install it with: {ONNXRUNTIME_INSTALL}") from None
        options = onnxruntime.SessionOptions()
        options.log_severity_level = 3
        options.add_session_config_entry("session.intra_op.allow_spinning", "0")
        options.add_session_config_entry("session.inter_op.allow_spinning", "0")
        try:
            self._session = onnxruntime.InferenceSession(
                str(path), options, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own exception types
            reason = str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__
            raise PipelineError(f"onnxruntime cannot load {path}: {reason}",
                                "check that the file is an ONNX model") from None
        self._input = self._session.get_inputs()[0].name

    def run(self, blob: np.ndarray) -> Sequence[np.ndarray]:
        return self._session.run(None, {self._input: blob})


def load_network(profile: ModelProfile, base_dir: Path, model: str | None = None,
                 config: str | None = None, backend: Backend = "opencv") -> Network:
    """The network of `profile` (its files possibly overridden by the stage) on `backend`."""
    model_path = resolve_file(model or profile.model, base_dir, profile, "model file")
    if backend == "auto":
        backend = "onnxruntime" if profile.format == "onnx" and onnxruntime_available() \
            else "opencv"
    if backend == "onnxruntime":
        if profile.format != "onnx":
            raise PipelineError(f"backend onnxruntime runs ONNX models; {profile.name} is "
                                f"{profile.format}", "use backend: opencv for this model")
        _refuse_non_model(profile, model_path, binary=True)
        return OnnxRuntimeNetwork(model_path)
    return OpenCvNetwork(load_net(profile, base_dir, model, config))


def onnxruntime_available() -> bool:
    """Whether the optional onnxruntime package can be imported."""
    try:
        import onnxruntime  # noqa: F401
    except ImportError:
        return False
    return True


def load_net(profile: ModelProfile, base_dir: Path, model: str | None = None,
             config: str | None = None) -> cv2.dnn.Net:
    """The network of `profile` loaded by OpenCV (with its files possibly overridden)."""
    model_path = resolve_file(model or profile.model, base_dir, profile, "model file")
    config_ref = config or profile.config
    config_path = resolve_file(config_ref, base_dir, profile, "config file") if config_ref \
        else None
    _refuse_non_model(profile, model_path, binary=True)
    if config_path is not None:
        _refuse_non_model(profile, config_path, binary=False)
    try:
        with captured_stderr():
            net = _read(profile, model_path, config_path)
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


def _read(profile: ModelProfile, model_path: Path, config_path: Path | None) -> cv2.dnn.Net:
    if profile.format == "caffe":
        prototxt = _required(config_path, profile)
        problem = caffe_mismatch(prototxt, model_path)
        if problem:
            raise PipelineError(f"{profile.name}: the prototxt and the caffemodel do not "
                                f"match: {problem}",
                                "use the .prototxt that came with these weights")
        return cv2.dnn.readNetFromCaffe(str(prototxt), str(model_path))
    if profile.format == "darknet":
        cfg = _required(config_path, profile)
        problem = darknet_mismatch(cfg, model_path)
        if problem:
            raise PipelineError(f"{profile.name}: the cfg and the weights do not match: "
                                f"{problem}", "use the .weights trained with this .cfg")
        return cv2.dnn.readNetFromDarknet(str(cfg), str(model_path))
    if profile.format == "onnx":
        return cv2.dnn.readNetFromONNX(str(model_path))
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
    return cv2.dnn.readNetFromTensorflow(str(model_path), str(config_path))


_FORMAT_NAMES = {"caffe": "a Caffe model", "darknet": "Darknet weights",
                 "onnx": "an ONNX model", "tensorflow": "a TensorFlow graph"}


def _refuse_non_model(profile: ModelProfile, path: Path, binary: bool) -> None:
    """One line naming what `path` is when it is clearly not a model file."""
    what = not_a_model(path, binary)
    if what is not None:
        kind = "a config file" if not binary else _FORMAT_NAMES[profile.format]
        raise PipelineError(f"{path} is not {kind}: it is {what}",
                            "download the real file (not its web page) and point the "
                            "pipeline at it")


@contextlib.contextmanager
def captured_stderr() -> Iterator[None]:
    """Send what native code writes to file descriptor 2 to a temporary file meanwhile."""
    try:
        saved = os.dup(2)
    except OSError:  # no stderr at all: nothing to capture
        yield
        return
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)


def _required(path: Path | None, profile: ModelProfile) -> Path:
    if path is None:
        raise PipelineError(f"{profile.name}: a {profile.format} model needs a config file",
                            "set `config:` in the profile or the stage")
    return path


def forward(network: Network | cv2.dnn.Net, image: np.ndarray,
            profile: ModelProfile) -> tuple[Sequence[np.ndarray], tuple[float, float]]:
    """Outputs of one pass over `image`, and the frame-pixel size the input stands for."""
    prepared = prepare(image, profile)
    if isinstance(network, cv2.dnn.Net):
        network = OpenCvNetwork(network)
    return network.run(prepared.blob), prepared.covers
