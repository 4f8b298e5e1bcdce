"""The progress arithmetic: counts across inputs and the time left, on a fake clock."""

from __future__ import annotations

import pytest

from aerovis.cli import progress
from aerovis.cli.progress import PlainProgress, RunCount


class _Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def clock(monkeypatch: pytest.MonkeyPatch) -> _Clock:
    fake = _Clock()
    monkeypatch.setattr(progress.time, "monotonic", fake)
    return fake


def test_time_left_is_for_the_whole_run_when_every_length_is_known(clock: _Clock) -> None:
    count = RunCount.of([100, 300])
    count.start_input("a.mp4", 100)
    for _ in range(50):
        count.advance()
    clock.now += 5.0  # 10 frames/s
    assert count.seconds_left() == pytest.approx(35.0)  # 350 frames to go of 400
    assert count.left_text() == "0:00:35 left"


def test_time_left_is_for_the_input_when_a_later_length_is_unknown(clock: _Clock) -> None:
    count = RunCount.of([100, None])
    count.start_input("a.mp4", 100)
    for _ in range(20):
        count.advance()
    clock.now += 2.0
    assert count.total_overall is None
    assert count.seconds_left() == pytest.approx(8.0)  # 80 frames of this input at 10/s
    count.start_input("udp://@:5000", None)
    count.advance()
    assert count.seconds_left() is None and count.left_text() == ""


def test_plain_lines_count_inputs_and_wait_their_interval(
    clock: _Clock, capsys: pytest.CaptureFixture[str],
) -> None:
    plain = PlainProgress([10, 10], interval_s=10.0)
    plain.start_source("a.mp4", 10)
    for _ in range(10):
        clock.now += 0.5
        plain.advance()
    plain.start_source("b.mp4", 10)
    for _ in range(10):
        clock.now += 0.5
        plain.advance()
    lines = capsys.readouterr().err.splitlines()
    assert lines == ["aerovis: progress: input 2/2 b.mp4: 10/10 frames (20/20 in all), "
                     "2.0 frames/s, 0:00:00 left"]
