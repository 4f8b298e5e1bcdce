"""`aerovis models fetch` and `install`: put a profile's model file into the user cache.

fetch downloads the profile's pinned file (its `download` section) and keeps it only when its
sha256 matches; nothing half-downloaded or unverified stays in the cache. `AEROVIS_MODELS_URL`
replaces the folder part of the URL (a mirror, or a local server in tests): the file name
and the pinned hash stay the same. install copies a file the user already has, after loading
it and checking that its outputs are what the profile's decoder reads; a different sha256
than the pinned one (another export of the same model) is a warning, not a refusal.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import urllib.error
import urllib.request
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from aerovis.detectors.check import output_problem
from aerovis.detectors.file_kind import not_a_model
from aerovis.detectors.net import load_network
from aerovis.detectors.profile import ModelProfile, load_profile, shipped_profiles
from aerovis.detectors.store import cache_dir
from aerovis.errors import InputError, PipelineError, UsageError

MIRROR_ENV = "AEROVIS_MODELS_URL"
_CHUNK = 1 << 16

#: Called with (bytes so far, total bytes or None) while downloading.
Progress = Callable[[int, int | None], None]


@dataclass(frozen=True, slots=True)
class Installed:
    """Where a model file went, and a warning for the user, if any."""

    path: Path
    warning: str | None = None


def fetchable_profiles() -> dict[str, ModelProfile]:
    """Shipped profiles that can be fetched, by download name and by profile name."""
    found: dict[str, ModelProfile] = {}
    for name, path in shipped_profiles().items():
        profile = load_profile(name, path.parent)
        if profile.download is not None:
            found[profile.download.name] = profile
            found[name] = profile
    return found


def profile_for(name: str, command: str) -> ModelProfile:
    """The profile `aerovis models fetch|install NAME` means: a download name, a shipped
    profile name, or a profile file."""
    known = fetchable_profiles()
    if name in known:
        return known[name]
    if name in shipped_profiles():
        profile = load_profile(name, Path.cwd())
        if command == "fetch":
            raise UsageError(f"{name} cannot be fetched: {profile.source or 'no download'}",
                             _names_hint(known))
        return profile
    if Path(name).suffix in (".yaml", ".yml") and Path(name).is_file():
        return load_profile(str(Path(name).resolve()), Path.cwd())
    raise UsageError(f"no model named {name!r}", _names_hint(known))


def _names_hint(known: dict[str, ModelProfile]) -> str:
    names = sorted({p.download.name for p in known.values() if p.download})
    return f"models that can be fetched: {', '.join(names)} (see `aerovis models`)"


def _target(profile: ModelProfile) -> Path:
    name = Path(profile.model)
    if profile.model.startswith("package:") or len(name.parts) != 1:
        raise UsageError(f"{profile.name}'s model ({profile.model}) is not a cache file",
                         profile.source or "give its path in the pipeline")
    return cache_dir() / name.name


def download_url(profile: ModelProfile) -> str:
    """The URL fetch reads: the pinned one, or the same file name under AEROVIS_MODELS_URL."""
    assert profile.download is not None
    mirror = os.environ.get(MIRROR_ENV, "").rstrip("/")
    if mirror:
        if not mirror.startswith(("http://", "https://", "file://")):
            raise UsageError(f"{MIRROR_ENV}={mirror!r} is not a URL",
                             "give http://HOST/FOLDER, https://... or file:///FOLDER")
        return f"{mirror}/{profile.download.url.rsplit('/', 1)[-1]}"
    return profile.download.url


def fetch(profile: ModelProfile, progress: Progress | None = None) -> Installed:
    """Download the profile's model into the cache, verified against its pinned sha256."""
    if profile.download is None:
        raise UsageError(f"{profile.name} has no download", profile.source or None)
    target = _target(profile)
    url = download_url(profile)
    target.parent.mkdir(parents=True, exist_ok=True)
    handle, temp_name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.",
                                         suffix=".part")
    temp = Path(temp_name)
    try:
        digest = _download(url, handle, progress)
        if digest != profile.download.sha256:
            raise InputError(f"the file at {url} has sha256 {digest}, not the pinned "
                             f"{profile.download.sha256}; nothing was kept",
                             "check the URL (and AEROVIS_MODELS_URL), or install a copy you "
                             "trust with `aerovis models install`")
        os.replace(temp, target)
    finally:
        temp.unlink(missing_ok=True)
    return Installed(target)


def _download(url: str, handle: int, progress: Progress | None) -> str:
    """Stream `url` into the open file `handle`; the sha256 of what arrived."""
    digest = hashlib.sha256()
    try:
        with os.fdopen(handle, "wb") as out, urllib.request.urlopen(url, timeout=30) as reply:
            length = reply.headers.get("Content-Length")
            total = int(length) if length and length.isdigit() else None
            done = 0
            while chunk := reply.read(_CHUNK):
                out.write(chunk)
                digest.update(chunk)
                done += len(chunk)
                if progress is not None:
                    progress(done, total)
    except urllib.error.HTTPError as exc:
        raise InputError(f"cannot download {url}: HTTP {exc.code} {exc.reason}",
                         "check the URL, or install a copy you have with "
                         "`aerovis models install`") from None
    except (urllib.error.URLError, TimeoutError, ConnectionError) as exc:
        reason = getattr(exc, "reason", exc)
        raise InputError(f"cannot download {url}: {reason}",
                         "check the network, or install a copy you have with "
                         "`aerovis models install`") from None
    except OSError as exc:
        raise InputError(f"cannot write the model cache {cache_dir()}: {exc.strerror}",
                         "set XDG_CACHE_HOME to a writable folder") from None
    return digest.hexdigest()


def install(profile: ModelProfile, source: Path) -> Installed:
    """Copy `source` into the cache as the profile's model, after checking it is one."""
    target = _target(profile)
    if profile.config is not None:
        raise UsageError(f"{profile.name} needs two files ({profile.model}, {profile.config}); "
                         "install copies one-file models",
                         "put both files in a folder on AEROVIS_MODELS")
    if not source.is_file():
        raise InputError(f"{source} is not a file", "give the path of the model file")
    what = not_a_model(source, binary=True)
    if what is not None:
        raise InputError(f"{source} is not a model file: it is {what}",
                         "download the real file (not its web page)")
    try:
        network = load_network(profile, source.parent, str(source.resolve()), None)
    except PipelineError as exc:
        raise InputError(f"{source} does not load as {profile.name}'s {profile.format} model: "
                         f"{exc.message}") from None
    problem = output_problem(network, profile)
    if problem is not None:
        raise InputError(f"{source} is not a {profile.name} model: {problem}",
                         "install a file with the same outputs, or write your own profile")
    warning = None
    if profile.download is not None:
        with source.open("rb") as handle:
            digest = hashlib.file_digest(handle, "sha256").hexdigest()
        if digest != profile.download.sha256:
            warning = (f"{source.name} has sha256 {digest[:12]}..., not the pinned "
                       f"{profile.download.sha256[:12]}... of {profile.download.url}; it loads "
                       "and its outputs fit, so it was installed")
    target.parent.mkdir(parents=True, exist_ok=True)
    temp = target.with_name(f".{target.name}.part")
    try:
        shutil.copyfile(source, temp)
        os.replace(temp, target)
    except OSError as exc:
        temp.unlink(missing_ok=True)
        raise InputError(f"cannot write {target}: {exc.strerror}",
                         "set XDG_CACHE_HOME to a writable folder") from None
    return Installed(target, warning)
