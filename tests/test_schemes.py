"""URL schemes typed in capitals are the schemes aerovis knows; file names stay as given."""

from __future__ import annotations

import pytest

from aerovis.schemes import lower_scheme


@pytest.mark.parametrize(("given", "meant"), [
    ("UDP://@:5000", "udp://@:5000"),
    ("Rtsp://cam:554/Live", "rtsp://cam:554/Live"),  # the path keeps its case
    ("RTMP://@:1935/live/KEY", "rtmp://@:1935/live/KEY"),
    ("MAVLINK:udpout:127.0.0.1:14550", "mavlink:udpout:127.0.0.1:14550"),
    ("rtp://@:5004", "rtp://@:5004"),
    ("Flight.MP4", "Flight.MP4"),  # not a URL
    ("C:/clips/a.mp4", "C:/clips/a.mp4"),  # a drive letter, not a scheme
    ("HTTP://host/a.mp4", "HTTP://host/a.mp4"),  # not one aerovis reads: refused as given
    ("UDP:notes.txt", "UDP:notes.txt"),  # a file name with a colon
])
def test_known_schemes_are_lowered(given: str, meant: str) -> None:
    assert lower_scheme(given) == meant
