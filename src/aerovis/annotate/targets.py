"""Refusing an output path that names one of the inputs (it would destroy the input).

Kept as one small function so that it can merge with the check `detect --out` gets.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from aerovis.errors import UsageError


def refuse_input_as_output(output: Path, inputs: Iterable[Path], option: str) -> None:
    """Raise a usage error (exit 2) if `output` is the same file as any of `inputs`."""
    target = os.path.realpath(output)
    for source in inputs:
        same = (os.path.samefile(output, source) if output.exists() and source.exists()
                else target == os.path.realpath(source))
        if same:
            raise UsageError(f"{option} {output} is the input {source}; writing it would "
                             "destroy the input", "give another output path")
