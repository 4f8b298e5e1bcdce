"""Loopback helpers for the UDP tests: free ports, a lossy relay, a datagram receiver."""

from __future__ import annotations

import random
import socket
import threading
import time


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing holds right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class Relay:
    """Forwards datagrams from one loopback port to another, dropping a share of them, and
    all of those in the first `skip_first_s` seconds after the first one (a receiver that
    joins a stream mid-way)."""

    def __init__(self, listen_port: int, target_port: int, drop: float, seed: int = 7,
                 skip_first_s: float = 0.0) -> None:
        self._in = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._in.bind(("127.0.0.1", listen_port))
        self._in.settimeout(0.2)
        self._out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._target = ("127.0.0.1", target_port)
        self._drop = drop
        self._random = random.Random(seed)
        self._skip_first_s = skip_first_s
        self._first_at: float | None = None
        self._stop = threading.Event()
        self.forwarded = self.dropped = 0
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data = self._in.recv(65536)
            except TimeoutError:
                continue
            now = time.monotonic()
            self._first_at = self._first_at or now
            if now - self._first_at < self._skip_first_s or self._random.random() < self._drop:
                self.dropped += 1
                continue
            self._out.sendto(data, self._target)
            self.forwarded += 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self._in.close()
        self._out.close()


class Receiver:
    """Collects datagrams arriving on a loopback port."""

    def __init__(self) -> None:
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._socket.bind(("127.0.0.1", 0))
        self._socket.settimeout(0.2)
        self.port = self._socket.getsockname()[1]
        self.datagrams: list[bytes] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self.datagrams.append(self._socket.recv(65536))
            except TimeoutError:
                continue

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self._socket.close()
