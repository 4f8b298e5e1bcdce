"""Render the CLI reference (`cli/reference.md`) from the commands' own `--help` text.

`python -m aerovis.cli.reference > cli/reference.md` regenerates it; a test fails when the
checked-in copy differs from what the code prints, so the reference cannot drift.
"""

from __future__ import annotations

import contextlib
import io

from aerovis.cli.app import app, main

HEADER = """# aerovis command-line reference

Generated from `--help` by `python -m aerovis.cli.reference > cli/reference.md`; do not edit by
hand (a test compares it with the code). Exit codes: 0 done, 1 internal error, 2 usage, pipeline
or calibration file invalid, 3 an input could not be opened or read, 4 a live stream timed out or
was lost, 130 interrupted (Ctrl-C), 143 terminated (SIGTERM).
"""


def help_text(args: list[str]) -> str:
    """What `aerovis ARGS --help` prints."""
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer), contextlib.suppress(SystemExit):
        main([*args, "--help"])
    return buffer.getvalue()


def command_names() -> list[str]:
    """The registered sub-commands, in the order `aerovis --help` lists them."""
    return [info.name or "" for info in app.registered_commands]


def render_reference() -> str:
    """The whole reference document."""
    parts = [HEADER, "## aerovis\n", "```text\n" + help_text([]) + "```\n"]
    for name in command_names():
        parts += [f"## aerovis {name}\n", "```text\n" + help_text([name]) + "```\n"]
    return "\n".join(parts)


if __name__ == "__main__":
    print(render_reference(), end="")
