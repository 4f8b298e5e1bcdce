"""JSON lines over UDP: each record one datagram, to a ground station or a robot's planner."""

from __future__ import annotations

import socket
from collections.abc import Callable
from typing import Any

from aerovis.errors import UsageError
from aerovis.sinks.jsonl import encode_record

#: The largest UDP payload over IPv4.
MAX_DATAGRAM = 65507


def parse_udp_target(text: str, option: str = "--out") -> tuple[str, int]:
    """`udp://HOST:PORT` to a resolved (address, port); refused unless HOST resolves.
    `option` names the flag in the messages."""
    body = text.removeprefix("udp://").rstrip("/")
    host, sep, port_text = body.rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port_text.isdigit() or not 1 <= int(port_text) <= 65535:
        raise UsageError(f"malformed {option} {text!r}",
                         "write udp://HOST:PORT, e.g. udp://127.0.0.1:9000")
    try:
        info = socket.getaddrinfo(host, int(port_text), type=socket.SOCK_DGRAM)
    except socket.gaierror:
        raise UsageError(f"{option} {text!r}: host {host!r} does not resolve",
                         "give a literal address or a resolvable name") from None
    address = info[0][4]
    return address[0], int(port_text)


class UdpSink:
    """Sends each record as one datagram; a record too long for one is reported, not cut."""

    def __init__(self, target: str, warn: Callable[[str], None]) -> None:
        self.address = parse_udp_target(target)
        family = socket.AF_INET6 if ":" in self.address[0] else socket.AF_INET
        self._socket = socket.socket(family, socket.SOCK_DGRAM)
        self._warn = warn
        self.too_long = 0
        #: Datagrams the system refused to send (no route, a broadcast address), per reason.
        self.failed: dict[str, int] = {}

    def write(self, record: dict[str, Any]) -> None:
        data = encode_record(record).encode("utf-8")
        if len(data) > MAX_DATAGRAM:
            self.too_long += 1
            self._warn(f"frame {record['frame']}: its JSON line is {len(data)} bytes, more than "
                       f"a UDP datagram holds ({MAX_DATAGRAM}); not sent over UDP")
            return
        try:
            self._socket.sendto(data, self.address)
        except OSError as exc:  # e.g. no route; the other sinks still get the record
            reason = exc.strerror or str(exc)
            if reason not in self.failed:  # once per reason; the count comes at the end
                self._warn(f"frame {record['frame']}: sending to {self._target()} failed: "
                           f"{reason} (the other outputs still get every record)")
            self.failed[reason] = self.failed.get(reason, 0) + 1

    def _target(self) -> str:
        return f"udp://{self.address[0]}:{self.address[1]}"

    def close(self) -> None:
        self._socket.close()
        for reason, count in self.failed.items():
            if count > 1:
                self._warn(f"{count} records not sent to {self._target()}: {reason}")
