"""Run the aerovis command with its stderr on a pseudo-terminal, as a user's shell would.

Progress bars are drawn only when stderr is a terminal; these tests need one and must keep
reading it, or the child blocks once the terminal's buffer is full.
"""

from __future__ import annotations

import os
import pty
import subprocess
import sys
import threading
from collections.abc import Mapping


def run_on_terminal(args: list[str], env: Mapping[str, str],
                    timeout_s: float = 120) -> tuple[int, str, str]:
    """Run `python -m aerovis ARGS` with stdout piped and stderr on a fresh pseudo-terminal;
    (exit code, stdout, everything the terminal got)."""
    master, slave = pty.openpty()
    process = subprocess.Popen([sys.executable, "-m", "aerovis", *args],
                               stdout=subprocess.PIPE, stderr=slave, text=True, env=dict(env))
    os.close(slave)
    chunks: list[bytes] = []

    def drain() -> None:
        while True:
            try:
                chunk = os.read(master, 65536)
            except OSError:  # the child closed its end
                return
            if not chunk:
                return
            chunks.append(chunk)

    reader = threading.Thread(target=drain, daemon=True)
    reader.start()
    try:
        stdout, _ = process.communicate(timeout=timeout_s)
    finally:
        reader.join(timeout=10)
        os.close(master)
    return process.returncode, stdout, b"".join(chunks).decode(errors="replace")
