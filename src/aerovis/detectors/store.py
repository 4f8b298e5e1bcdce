"""Where model files live: the model search path and the user's model cache.

A profile names a model file by its bare file name; aerovis looks for it in each folder of
`AEROVIS_MODELS` (folders separated by `:`) and then in the user cache,
`$XDG_CACHE_HOME/aerovis/models` (`~/.cache/aerovis/models`), where `aerovis models fetch`
and `aerovis models install` put files. Nothing is ever downloaded while a pipeline runs.
"""

from __future__ import annotations

import os
from pathlib import Path

MODELS_ENV = "AEROVIS_MODELS"


def cache_dir() -> Path:
    """The user's model cache (created by fetch/install, not by looking)."""
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    base = Path(xdg) if os.path.isabs(xdg) else Path.home() / ".cache"
    return base / "aerovis" / "models"


def search_path() -> list[Path]:
    """The folders searched for a model file, in order: `AEROVIS_MODELS`, then the cache."""
    folders = [Path(p).expanduser() for p in os.environ.get(MODELS_ENV, "").split(":") if p]
    return [*folders, cache_dir()]


def find_model_file(name: str) -> Path | None:
    """The first file called `name` on the search path, or None."""
    for folder in search_path():
        candidate = folder / name
        if candidate.is_file():
            return candidate
    return None


def describe_search_path() -> str:
    """The searched folders as one line, for error messages."""
    env = f" (from {MODELS_ENV})" if os.environ.get(MODELS_ENV) else \
        f" (set {MODELS_ENV} to add folders)"
    return ", ".join(str(p) for p in search_path()) + env
