"""`aerovis models`, `models fetch` (from a local HTTP server on loopback) and `models install`,
and their bad inputs: one line on stderr, the documented exit code, nothing left behind."""

from __future__ import annotations

import functools
import hashlib
import http.server
import json
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from test_person import _onnx_constant_model

from conftest import REPO

YOLOX = REPO.parent / "shared" / "models" / "yolox-nano" / "yolox_nano.onnx"
needs_yolox = pytest.mark.skipif(not YOLOX.is_file(), reason=f"{YOLOX} is absent")
MEGVII_SHA256 = "c789161ed43c8269fcd4e67c67eeeb4e80c622da2eb296a20bc6007bd18a0b7d"


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: object) -> None:
        pass


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[Path, str]]:
    """A folder served over HTTP on 127.0.0.1 (a free port), and its base URL."""
    folder = tmp_path / "served"
    folder.mkdir()
    handler = functools.partial(_QuietHandler, directory=str(folder))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield folder, f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=5)


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty user model cache, and no AEROVIS_MODELS folders."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.delenv("AEROVIS_MODELS", raising=False)
    monkeypatch.delenv("AEROVIS_MODELS_URL", raising=False)
    return tmp_path / "xdg" / "aerovis" / "models"


def _one_error(stderr: str) -> str:
    (line,) = stderr.strip().splitlines()
    assert line.startswith("aerovis: error: ") and "Traceback" not in stderr
    return line


def _test_profile(folder: Path, url: str, sha256: str) -> Path:
    profile = folder / "test-model.yaml"
    profile.write_text("name: test-model\nformat: onnx\nmodel: test_model.onnx\n"
                       "input_size: [64, 64]\ndecoder: yolov5\nclasses: [person, dog]\n"
                       f"download:\n  name: test-model\n  url: {url}\n  sha256: {sha256}\n")
    return profile


def test_the_list_says_for_each_profile_whether_its_file_is_found(cli, cache: Path,
                                                                   monkeypatch) -> None:
    rows = {r["name"]: r for r in json.loads(cli("models", "--json").stdout)}
    assert {"ssdlite-person", "yolox-nano-coco", "mobilenet-ssd-voc",
            "mobilenet-ssd-voc-paper"} <= set(rows)
    assert rows["yolox-nano-coco"]["found"] is False
    assert "aerovis models fetch yolox-nano" in rows["yolox-nano-coco"]["how"]
    assert rows["yolox-nano-coco"]["fetch"] == "yolox-nano"
    assert "AEROVIS_MODELS" in rows["mobilenet-ssd-voc"]["how"]
    folder = cache.parent.parent / "mine"
    folder.mkdir(parents=True)
    (folder / "yolox_nano.onnx").write_bytes(b"x" * 10)
    monkeypatch.setenv("AEROVIS_MODELS", str(folder))
    result = cli("models")
    assert result.code == 0
    assert f"found: {folder / 'yolox_nano.onnx'}" in result.stdout
    assert f"search path: {folder}, {cache}" in result.stdout
    (folder / "MobileNetSSD_deploy.caffemodel").write_bytes(b"x")
    rows = {r["name"]: r for r in json.loads(cli("models", "--json").stdout)}
    assert rows["mobilenet-ssd-voc"]["found"] is False  # the prototxt is still missing
    (folder / "MobileNetSSD_deploy.prototxt").write_text("name: 'x'\n")
    rows = {r["name"]: r for r in json.loads(cli("models", "--json").stdout)}
    assert rows["mobilenet-ssd-voc"]["config_path"] == str(folder / "MobileNetSSD_deploy.prototxt")


def test_fetch_downloads_and_verifies_the_pinned_file(cli, cache: Path, served) -> None:
    folder, base = served
    payload = np.random.default_rng(0).bytes(300_000)
    (folder / "weights.onnx").write_bytes(payload)
    profile = _test_profile(folder, f"{base}/weights.onnx", hashlib.sha256(payload).hexdigest())
    result = cli("models", "fetch", profile)
    assert result.code == 0, result.stderr
    assert (cache / "test_model.onnx").read_bytes() == payload
    assert "verified sha256" in result.stderr
    assert [p.name for p in cache.iterdir()] == ["test_model.onnx"]


def test_a_download_whose_hash_differs_leaves_nothing(cli, cache: Path, served,
                                                     monkeypatch) -> None:
    """The shipped yolox-nano pin, fetched from a mirror (AEROVIS_MODELS_URL) that serves
    other bytes under the same name."""
    folder, base = served
    (folder / "yolox_nano.onnx").write_bytes(b"not Megvii's file" * 1000)
    monkeypatch.setenv("AEROVIS_MODELS_URL", base)
    result = cli("models", "fetch", "yolox-nano")
    assert result.code == 3
    line = _one_error(result.stderr)
    assert f"{base}/yolox_nano.onnx" in line and f"not the pinned {MEGVII_SHA256}" in line
    assert not cache.exists() or list(cache.iterdir()) == []


def test_fetch_of_a_missing_file_or_a_dead_server_exits_3(cli, cache: Path, served,
                                                         monkeypatch) -> None:
    _, base = served
    monkeypatch.setenv("AEROVIS_MODELS_URL", base)
    result = cli("models", "fetch", "yolox-nano")
    assert result.code == 3 and "HTTP 404" in _one_error(result.stderr)
    monkeypatch.setenv("AEROVIS_MODELS_URL", "http://127.0.0.1:9")  # discard port: refused
    result = cli("models", "fetch", "yolox-nano")
    assert result.code == 3 and "cannot download" in _one_error(result.stderr)
    assert not cache.exists() or list(cache.iterdir()) == []


@pytest.mark.parametrize("name", ["yolo-nano", "ssdlite-person"])
def test_fetch_of_an_unknown_or_unfetchable_name_exits_2(cli, cache: Path, name: str) -> None:
    result = cli("models", "fetch", name)
    assert result.code == 2
    assert "models that can be fetched: yolox-nano" in _one_error(result.stderr)


@needs_yolox
def test_install_checks_the_file_and_warns_about_another_hash(cli, cache: Path) -> None:
    result = cli("models", "install", "yolox-nano", YOLOX)
    assert result.code == 0, result.stderr
    assert "warning: yolox_nano.onnx has sha256 " in result.stderr
    assert f"not the pinned {MEGVII_SHA256[:12]}" in result.stderr
    assert (cache / "yolox_nano.onnx").read_bytes() == YOLOX.read_bytes()
    rows = {r["name"]: r for r in json.loads(cli("models", "--json").stdout)}
    assert rows["yolox-nano-coco"]["path"] == str(cache / "yolox_nano.onnx")
    assert cli("validate", "person-yolox").code == 0


@pytest.mark.parametrize(("content", "what"), [
    (b"", "an empty file"),
    (b"<!DOCTYPE html><html><head><title>GitHub</title></head></html>", "an HTML page"),
    (b"version https://git-lfs.github.com/spec/v1\noid sha256:abc\nsize 3659407\n",
     "a Git LFS pointer"),
    (b"name: not a model\n", "a text file"),
])
def test_install_of_a_file_that_is_not_a_model_exits_3(cli, cache: Path, tmp_path: Path,
                                                       content: bytes, what: str) -> None:
    bad = tmp_path / "yolox_nano.onnx"
    bad.write_bytes(content)
    result = cli("models", "install", "yolox-nano", bad)
    assert result.code == 3
    assert f"is not a model file: it is {what}" in _one_error(result.stderr)
    assert not cache.exists()


def test_install_of_random_bytes_or_another_layout_exits_3(cli, cache: Path,
                                                           tmp_path: Path) -> None:
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(np.random.default_rng(2).bytes(5000))
    result = cli("models", "install", "yolox-nano", junk)
    assert result.code == 3 and "does not load as yolox-nano-coco" in _one_error(result.stderr)
    other = tmp_path / "other.onnx"  # a yolov5-style [1, 3549, 85]? no: [1, 100, 85]
    _onnx_constant_model(other, np.zeros((1, 100, 85), np.float32))
    result = cli("models", "install", "yolox-nano", other)
    assert result.code == 3
    line = _one_error(result.stderr)
    assert "is not a yolox-nano-coco model: the yolox decoder does not understand" in line
    assert not cache.exists()
    missing = cli("models", "install", "yolox-nano", tmp_path / "nope.onnx")
    assert missing.code == 3 and "is not a file" in _one_error(missing.stderr)


def test_install_of_a_two_file_model_points_at_the_search_path(cli, cache: Path,
                                                              tmp_path: Path) -> None:
    weights = tmp_path / "MobileNetSSD_deploy.caffemodel"
    weights.write_bytes(b"\x0a\x03abc")
    result = cli("models", "install", "mobilenet-ssd-voc", weights)
    assert result.code == 2
    assert "put both files in a folder on AEROVIS_MODELS" in _one_error(result.stderr)


def test_a_mirror_that_is_not_a_url_is_named(cli, monkeypatch) -> None:
    monkeypatch.setenv("AEROVIS_MODELS_URL", "notaurl")
    result = cli("models", "fetch", "yolox-nano")
    assert result.code == 2, result.stderr
    assert result.stderr.strip() == ("aerovis: error: AEROVIS_MODELS_URL='notaurl' is not a "
                                     "URL; give http://HOST/FOLDER, https://... or "
                                     "file:///FOLDER")
