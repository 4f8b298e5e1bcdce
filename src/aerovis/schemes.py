"""URL schemes as a user may type them: `UDP://` and `MAVLINK:` mean `udp://` and `mavlink:`.

A URL's scheme is case-insensitive (RFC 3986), and an input or output aerovis does not
recognise as a URL is a file name: `--out MAVLINK:udpout:HOST:PORT` wrote a file of that
name. Every argument that may be a URL goes through `lower_scheme` first.
"""

from __future__ import annotations

#: The schemes aerovis reads or sends to (and srt://, which it names when refusing it).
URL_SCHEMES = ("udp", "rtp", "tcp", "rtsp", "rtmp", "srt")


def lower_scheme(text: str) -> str:
    """`text` with a known scheme in lower case (`RTSP://cam/live` -> `rtsp://cam/live`,
    `MAVLINK:udpout:...` -> `mavlink:udpout:...`); anything else unchanged."""
    head, sep, rest = text.partition(":")
    if not sep or head == head.lower():
        return text
    scheme = head.lower()
    if scheme == "mavlink" or (scheme in URL_SCHEMES and rest.startswith("//")):
        return scheme + sep + rest
    return text
