"""Glass-to-glass latency of `aerovis detect udp://...` on loopback, against a bare receiver.

    python benchmarks/stream_latency.py [--seconds 10] [--soak 60]
        [--protocols mpegts,h264,rtp,tcp,rtsp,rtsp-udp,rtmp] [--rounds 3]

A sender process (samples/udp_send.py) streams the sample clip at 1280x720 and 30 frames/s,
drawing each frame's number into its corner and logging when it sent it. In this process,
a bare PyAV receiver (same FFmpeg options, decode only) and then aerovis (UdpSource, the
red-obstacle pipeline, the JSON line written) read the mark of each frame and note when it
was decoded or written. Latency is written time minus sent time; "added" is aerovis's median
minus the bare receiver's. A third run with `--live every` counts how many of the frames sent
arrive and how late the first one is (the probe's delay). The soak run streams for `--soak`
seconds into a deliberately slow pipeline with the `latest` policy and prints latency and
resident memory per interval.

RTP (`rtp://`, as PX4 sends to QGroundControl): the sender is FFmpeg's RTP muxer (PyAV), the
bare receiver FFmpeg's own RTP demuxer reading an SDP (decode only), aerovis its RtpSource.
TCP (`tcp://`): samples/tcp_serve.py serves a raw H.264 stream and, for the AR.Drone's
framing, PaVE frames; the bare receiver is FFmpeg's tcp:// protocol and H.264 demuxer on the
raw stream (FFmpeg cannot read PaVE), aerovis its TcpSource on each.
RTSP: the sender's MPEG-TS goes to a real RTSP server (gst-rtsp-server, tests/rtsp_server.py
run by the system python3, relaying a UDP port), which the bare receiver and aerovis read over
RTSP/TCP in turn. RTMP: a publisher process pushes the marked frames as FLV to the bare
receiver's, then aerovis's, RTMP listener. Both need the system packages the tests need.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from aerovis.errors import StreamError
from aerovis.frame import frame_record
from aerovis.pipeline.loader import load_pipeline_file
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.pipeline.shipped import resolve_pipeline
from aerovis.sinks.jsonl import encode_record
from aerovis.sources.live import LiveSource
from aerovis.sources.rtp import RtpSource
from aerovis.sources.tcp import TcpSource
from aerovis.sources.udp import DEMUXER_OPTIONS, UdpAddress, UdpSource

REPO = Path(__file__).resolve().parents[1]
FPS = 30


def _load_sender():
    spec = importlib.util.spec_from_file_location("udp_send", REPO / "samples" / "udp_send.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules["udp_send"] = module
    spec.loader.exec_module(module)
    return module


SENDER = _load_sender()
SENDER_SCRIPT = """
import json, sys
sys.path.insert(0, {samples!r})
import udp_send
frames = udp_send.read_frames(udp_send.Path({clip!r}))
sent = udp_send.send(frames, {url!r}, {fmt!r}, fps={fps}, count={count}, mark=True)
json.dump(sent, open({log!r}, "w"))
"""


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def start_sender(port: int, stream_format: str, count: int, log: Path) -> subprocess.Popen:
    code = SENDER_SCRIPT.format(samples=str(REPO / "samples"),
                                clip=str(REPO / "samples" / "red-obstacle.mp4"),
                                url=f"udp://127.0.0.1:{port}", fmt=stream_format, fps=FPS,
                                count=count, log=str(log))
    return subprocess.Popen([sys.executable, "-c", code])


#: What UdpSource used before it kept the probed packets, for comparison.
NOBUFFER_OPTIONS = {"fflags": "nobuffer", "flags": "low_delay", "probesize": "1000000",
                    "analyzeduration": "500000"}


def bare_receiver(
    port: int, stream_format: str, seconds: float, options: dict[str, str] | None = None,
) -> list[tuple[int, float]]:
    """Decode only, with the options UdpSource uses (or `options`); (frame number, time
    decoded)."""
    import av

    url = UdpAddress("127.0.0.1", port).ffmpeg_url()
    seen: list[tuple[int, float]] = []
    container = av.open(url, format=stream_format, options=dict(options or DEMUXER_OPTIONS),
                        timeout=(10, 2))
    stream = container.streams.video[0]
    stream.thread_type, stream.thread_count = "SLICE", 1
    stream.codec_context.flags |= int(av.codec.context.Flags.low_delay)
    deadline = time.time() + seconds
    try:
        for packet in container.demux(stream):
            for picture in packet.decode():
                seen.append((SENDER.read_mark(picture.to_ndarray(format="bgr24")), time.time()))
            if time.time() > deadline:
                break
    except av.error.ExitError:
        pass
    container.close()
    return seen


def aerovis_receiver(
    port: int, stream_format: str, seconds: float, pipeline: str, policy: str,
    sample: Callable[[], None] = lambda: None, source: LiveSource | None = None,
) -> list[tuple[int, float]]:
    """The detect loop on a live source (default: UDP on `port`): (frame number, time its
    JSON line was written)."""
    # a generous timeout: a busy machine can take seconds to start the sender
    source = source or UdpSource(f"udp://127.0.0.1:{port}", stream_format, policy,  # type: ignore[arg-type]
                                 timeout_s=10)
    return detect_live(source, seconds, pipeline, sample)


def detect_live(
    source: LiveSource, seconds: float, pipeline: str = "red-obstacle",
    sample: Callable[[], None] = lambda: None,
) -> list[tuple[int, float]]:
    """`aerovis detect`'s loop on any live source: (frame number, time its line was written)."""
    runner = PipelineRunner(load_pipeline_file(resolve_pipeline(pipeline)))
    deadline = time.time() + seconds
    source.should_stop = lambda: time.time() > deadline
    written: list[tuple[int, float]] = []
    with open(os.devnull, "w") as sink:
        try:
            for frame in source:
                number = SENDER.read_mark(frame.image)
                sink.write(encode_record(frame_record(frame, runner.process(frame))))
                sink.flush()
                written.append((number, time.time()))
                sample()
        except StreamError:  # the stream goes quiet once the sender stops
            if not written:
                raise
    return written


def latencies_ms(
    received: list[tuple[int, float]], log: Path, after_s: float = 0.0,
) -> list[float]:
    """Sorted latencies of the frames sent at least `after_s` after the first one."""
    sent = {number: at for number, at in json.loads(log.read_text())}
    start = min(sent.values())
    return sorted(1000 * (at - sent[number]) for number, at in received
                  if number in sent and sent[number] - start >= after_s)


def describe(values: list[float]) -> str:
    p95 = values[min(len(values) - 1, int(0.95 * len(values)))]
    return f"median {statistics.median(values):6.1f} ms, p95 {p95:6.1f} ms, n={len(values)}"


def arrival(received: list[tuple[int, float]], log: Path) -> str:
    """How much of what was sent arrived, and how late the first frame was."""
    sent = dict(json.loads(log.read_text()))
    if not received:
        return f"0 of {len(sent)} frames"
    first, at = received[0]
    return (f"{len({n for n, _ in received})} of {len(sent)} frames, the first is frame "
            f"{first}, {1000 * (at - sent[first]):.0f} ms after it was sent")


def measure(stream_format: str, seconds: float) -> None:
    """Latency of the bare receiver, then of aerovis with `latest` (the default); then how
    many frames aerovis gives with `every` from a stream it listens to before it starts."""
    count = int(seconds * FPS)
    results, steady = {}, {}
    runs = (("bare PyAV receiver", "bare"), ("bare, nobuffer (before)", "nobuffer"),
            ("aerovis", "latest"), ("aerovis --live every", "every"))
    for name, policy in runs:
        port = free_port()
        with tempfile.TemporaryDirectory() as tmp:
            log = Path(tmp) / "sent.json"
            sender = start_sender(port, stream_format, count, log)
            if policy in ("bare", "nobuffer"):
                got = bare_receiver(port, stream_format, seconds + 3,
                                    NOBUFFER_OPTIONS if policy == "nobuffer" else None)
            else:
                got = aerovis_receiver(port, stream_format, seconds + 3, "red-obstacle",
                                       policy)
            sender.wait(timeout=seconds + 30)
            results[name] = latencies_ms(got, log)
            steady[name] = latencies_ms(got, log, after_s=2.0)
            print(f"{stream_format}: {name}: {arrival(got, log)}")
    for name in results:
        print(f"{stream_format}: {name:<24} {describe(results[name])}; from 2 s on "
              f"median {statistics.median(steady[name]):.1f} ms")
    bare, ours = results["bare PyAV receiver"], results["aerovis"]
    print(f"{stream_format}: added by aerovis: median "
          f"{statistics.median(ours) - statistics.median(bare):+.1f} ms")


def bare_rtp_receiver(port: int, seconds: float, folder: Path) -> list[tuple[int, float]]:
    """FFmpeg's RTP demuxer from an SDP naming payload type 96 H.264 on `port`."""
    import av

    sdp = folder / "stream.sdp"
    sdp.write_text("v=0\no=- 0 0 IN IP4 127.0.0.1\ns=-\nc=IN IP4 127.0.0.1\nt=0 0\n"
                   f"m=video {port} RTP/AVP 96\na=rtpmap:96 H264/90000\n")
    options = {**DEMUXER_OPTIONS, "protocol_whitelist": "file,udp,rtp"}
    return decode_marks(av.open(str(sdp), format="sdp", options=options, timeout=(10, 2)),
                        seconds)


def bare_tcp_receiver(port: int, seconds: float) -> list[tuple[int, float]]:
    """FFmpeg's tcp:// protocol and raw H.264 demuxer, connecting until the server is up."""
    import av

    deadline = time.time() + 20
    while True:
        try:
            container = av.open(f"tcp://127.0.0.1:{port}", format="h264",
                                options=dict(DEMUXER_OPTIONS), timeout=(10, 2))
            return decode_marks(container, seconds)
        except av.error.ConnectionRefusedError:
            if time.time() > deadline:
                raise
            time.sleep(0.05)


def start_rtp_sender(port: int, count: int, log: Path) -> subprocess.Popen:
    code = SENDER_SCRIPT.format(samples=str(REPO / "samples"),
                                clip=str(REPO / "samples" / "red-obstacle.mp4"),
                                url=f"rtp://127.0.0.1:{port}", fmt="rtp", fps=FPS,
                                count=count, log=str(log))
    return subprocess.Popen([sys.executable, "-c", code])


def start_tcp_server(port: int, framing: str, count: int, log: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, str(REPO / "samples" / "tcp_serve.py"),
         str(REPO / "samples" / "red-obstacle.mp4"), "--port", str(port), "--framing",
         framing, "--frames", str(count), "--mark", "--log", str(log)],
        stdout=subprocess.DEVNULL)


def measure_protocol(protocol: str, seconds: float) -> None:
    """RTP or TCP: the bare FFmpeg receiver, then aerovis (`latest`), then `every`; for TCP
    also aerovis on PaVE frames."""
    count = int(seconds * FPS)
    runs = [("bare PyAV receiver", "bare", "raw"), ("aerovis source only", "source", "raw"),
            ("aerovis", "latest", "raw"), ("aerovis --live every", "every", "raw")]
    if protocol == "tcp":
        runs += [("pave source only", "source", "pave"),
                 ("aerovis --framing pave", "latest", "pave")]
    results = {}
    for name, policy, framing in runs:
        port = free_port() if protocol == "rtp" else free_tcp_port()
        with tempfile.TemporaryDirectory() as tmp:
            log = Path(tmp) / "sent.json"
            if protocol == "rtp":
                sender = start_rtp_sender(port, count, log)
            else:
                sender = start_tcp_server(port, framing, count, log)
            if policy == "bare":
                got = (bare_rtp_receiver(port, seconds + 3, Path(tmp)) if protocol == "rtp"
                       else bare_tcp_receiver(port, seconds + 3))
            else:
                live = "every" if policy == "every" else "latest"
                source = (RtpSource(f"rtp://127.0.0.1:{port}", policy=live, timeout_s=10)
                          if protocol == "rtp" else
                          TcpSource(f"tcp://127.0.0.1:{port}", framing=framing, policy=live,
                                    timeout_s=10))
                got = (source_only(source, seconds + 3) if policy == "source" else
                       aerovis_receiver(port, "", seconds + 3, "red-obstacle", live,
                                        source=source))
            sender.wait(timeout=seconds + 30)
            results[name] = latencies_ms(got, log)
            print(f"{protocol}: {name}: {arrival(got, log)}")
    for name, values in results.items():
        print(f"{protocol}: {name:<24} {describe(values)}")
    bare = statistics.median(results["bare PyAV receiver"])
    for name in ("aerovis source only", "aerovis", "pave source only",
                 "aerovis --framing pave"):
        if name in results:
            print(f"{protocol}: added by {name}: median "
                  f"{statistics.median(results[name]) - bare:+.1f} ms")


def source_only(source: LiveSource, seconds: float) -> list[tuple[int, float]]:
    """The live source's frames with no pipeline: what its receiver and decoder add."""
    deadline = time.time() + seconds
    source.should_stop = lambda: time.time() > deadline
    seen: list[tuple[int, float]] = []
    try:
        for frame in source:
            seen.append((SENDER.read_mark(frame.image), time.time()))
    except StreamError:
        if not seen:
            raise
    return seen


def free_tcp_port() -> int:
    """A TCP port on loopback that nothing holds right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def resident_mib() -> float:
    with open("/proc/self/status") as status:
        line = next(line for line in status if line.startswith("VmRSS:"))
    return int(line.split()[1]) / 1024


def soak(seconds: float) -> None:
    port = free_port()
    rss: list[tuple[float, float]] = []
    started = time.time()

    def sample() -> None:
        if not rss or time.time() - rss[-1][0] >= 5:
            rss.append((time.time(), resident_mib()))

    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "sent.json"
        sender = start_sender(port, "mpegts", int(seconds * FPS), log)
        got = aerovis_receiver(port, "mpegts", seconds + 3, str(REPO / "benchmarks" /
                                                                 "slow.yaml"), "latest", sample)
        sender.wait(timeout=seconds + 30)
        sent = {number: at for number, at in json.loads(log.read_text())}
    print(f"soak: {seconds:g} s into a slow pipeline ({len(got)} of {len(sent)} frames "
          "processed, the rest dropped by the latest policy)")
    window = 10.0
    for begin in range(0, int(seconds), int(window)):
        part = sorted(1000 * (at - sent[n]) for n, at in got
                      if n in sent and begin <= sent[n] - started < begin + window)
        memory = [m for at, m in rss if begin <= at - started < begin + window]
        if part:
            print(f"  {begin:3d}-{begin + window:3.0f} s: {describe(part)}, "
                  f"RSS {max(memory) if memory else float('nan'):.0f} MiB")


# RTSP and RTMP -------------------------------------------------------------------------------

RTMP_SENDER_SCRIPT = """
import json, sys, time
from fractions import Fraction
sys.path.insert(0, {samples!r})
import av, udp_send
frames = udp_send.read_frames(udp_send.Path({clip!r}))
deadline = time.time() + 30
while True:  # the listener may not be up yet
    try:
        container = av.open({url!r}, mode="w", format="flv")
        break
    except OSError:
        if time.time() > deadline:
            raise
        time.sleep(0.1)
stream = container.add_stream("libx264", rate={fps}, options={{
    "preset": "ultrafast", "tune": "zerolatency", "g": "{fps}", "x264-params": "scenecut=0"}})
stream.width, stream.height, stream.pix_fmt = 1280, 720, "yuv420p"
sent, started = [], time.perf_counter()
for number, image in zip(range({count}), udp_send._cycle(frames)):
    picture = image.copy()
    udp_send.draw_mark(picture, number)
    pause = started + number / {fps} - time.perf_counter()
    if pause > 0:
        time.sleep(pause)
    frame = av.VideoFrame.from_ndarray(picture, format="bgr24")
    frame.pts, frame.time_base = number, Fraction(1, {fps})
    for packet in stream.encode(frame):
        container.mux(packet)
    sent.append((number, time.time()))
container.close()
json.dump(sent, open({log!r}, "w"))
"""


def decode_marks(container, seconds: float) -> list[tuple[int, float]]:
    """The bare receiver's loop on an open container: (frame number, time decoded)."""
    import av

    stream = container.streams.video[0]
    stream.thread_type, stream.thread_count = "SLICE", 1
    stream.codec_context.flags |= int(av.codec.context.Flags.low_delay)
    seen: list[tuple[int, float]] = []
    deadline = time.time() + seconds
    try:
        for packet in container.demux(stream):
            for picture in packet.decode():
                seen.append((SENDER.read_mark(picture.to_ndarray(format="bgr24")), time.time()))
            if time.time() > deadline:
                break
    except (av.error.ExitError, av.error.EOFError, OSError):
        pass  # quiet, the end of the stream, or the sender closed the connection
    container.close()
    return seen


class RtspRelay:
    """gst-rtsp-server serving, at rtsp://127.0.0.1:PORT/live, the H.264 of the MPEG-TS that
    arrives on a UDP port."""

    def __init__(self, udp_port: int) -> None:
        self.port = free_tcp_port()
        self.url = f"rtsp://127.0.0.1:{self.port}/live"
        self.process = subprocess.Popen(
            ["/usr/bin/python3", str(REPO / "tests" / "rtsp_server.py"), "--port",
             str(self.port), "--relay-udp", str(udp_port)], stdout=subprocess.PIPE, text=True)
        assert self.process.stdout is not None
        if self.process.stdout.readline().strip() != "ready":
            raise SystemExit("the RTSP server did not start: see tests/rtsp_server.py")

    def wait_until_served(self, timeout_s: float = 30) -> None:
        """Until the server answers DESCRIBE: it prepares the stream from the first packets,
        so it refuses clients (5XX) until the sender has started."""
        import av

        deadline = time.time() + timeout_s
        while True:
            try:
                av.open(self.url, options={"rtsp_transport": "tcp"}, timeout=(5, 5)).close()
                return
            except av.error.FFmpegError:
                if time.time() > deadline:
                    raise
                time.sleep(0.2)

    def stop(self) -> None:
        self.process.terminate()
        self.process.wait(timeout=10)


RECEIVERS = ("bare PyAV receiver", "aerovis", "aerovis, minimal pipeline")
#: The pipeline of each aerovis receiver: the default's work, and next to none.
PIPELINES = {"aerovis": "red-obstacle",
             "aerovis, minimal pipeline": str(REPO / "benchmarks" / "minimal.yaml")}


def measure_rtsp(seconds: float, transport: str = "tcp", rounds: int = 1) -> None:
    """The bare PyAV receiver and aerovis (RtspSource, `latest`) on the same relayed stream,
    in alternating rounds, each joining a stream already running; RTP over `transport`."""
    import av

    from aerovis.sources.rtsp import DEMUXER_OPTIONS as RTSP_OPTIONS
    from aerovis.sources.rtsp import RtspSource

    count = int(seconds * FPS)
    results: dict[str, list[float]] = {name: [] for name in RECEIVERS}
    for name in RECEIVERS * rounds:
        udp_port = free_port()
        relay = RtspRelay(udp_port)
        with tempfile.TemporaryDirectory() as tmp:
            log = Path(tmp) / "sent.json"
            sender = start_sender(udp_port, "mpegts", count, log)
            try:
                relay.wait_until_served()
                if name in PIPELINES:
                    got = detect_live(RtspSource(relay.url, transport, "latest",  # type: ignore[arg-type]
                                                 timeout_s=10), seconds + 3, PIPELINES[name])
                else:
                    container = av.open(relay.url, options={**RTSP_OPTIONS,
                                                            "rtsp_transport": transport},
                                        timeout=(10, 3))
                    got = decode_marks(container, seconds + 3)
                sender.wait(timeout=seconds + 30)
            finally:
                relay.stop()
            results[name] += latencies_ms(got, log, after_s=2.0)
            print(f"rtsp/{transport}: {name}: {arrival(got, log)}")
    report(f"rtsp/{transport}", results)


def measure_rtmp(seconds: float, rounds: int = 1) -> None:
    """A publisher pushing to the bare PyAV listener, then to aerovis (RtmpSource, `latest`),
    in alternating rounds."""
    import av

    from aerovis.sources.rtmp import DEMUXER_OPTIONS as RTMP_OPTIONS
    from aerovis.sources.rtmp import RtmpSource

    count = int(seconds * FPS)
    results: dict[str, list[float]] = {name: [] for name in RECEIVERS}
    for name in RECEIVERS * rounds:
        port = free_tcp_port()
        url = f"rtmp://127.0.0.1:{port}/live/bench"
        with tempfile.TemporaryDirectory() as tmp:
            log = Path(tmp) / "sent.json"
            code = RTMP_SENDER_SCRIPT.format(samples=str(REPO / "samples"),
                                             clip=str(REPO / "samples" / "red-obstacle.mp4"),
                                             url=url, fps=FPS, count=count, log=str(log))
            sender = subprocess.Popen([sys.executable, "-c", code])
            if name in PIPELINES:
                got = detect_live(RtmpSource(url, "latest", timeout_s=30), seconds + 5,
                                  PIPELINES[name])
            else:
                container = av.open(url, format="flv", options=dict(RTMP_OPTIONS),
                                    timeout=(30, 3))
                got = decode_marks(container, seconds + 5)
            sender.wait(timeout=seconds + 30)
            results[name] += latencies_ms(got, log, after_s=2.0)
            print(f"rtmp: {name}: {arrival(got, log)}")
    report("rtmp", results)


def report(protocol: str, results: dict[str, list[float]]) -> None:
    """Latency from 2 s on (after the join or the probe), all rounds, and what aerovis adds."""
    for name, values in results.items():
        values.sort()
        print(f"{protocol}: {name:<26} from 2 s on: {describe(values)}")
    bare = statistics.median(results["bare PyAV receiver"])
    for name in PIPELINES:
        print(f"{protocol}: added by {name}: median "
              f"{statistics.median(results[name]) - bare:+.1f} ms")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10)
    parser.add_argument("--soak", type=float, default=60)
    parser.add_argument("--protocols", default="mpegts,h264,rtp,tcp,rtsp,rtsp-udp,rtmp",
                        help="comma-separated: mpegts, h264 (UDP), rtp, tcp (raw and PaVE), "
                        "rtsp (RTP over TCP), rtsp-udp, rtmp")
    parser.add_argument("--rounds", type=int, default=1,
                        help="alternating bare/aerovis rounds of the RTSP and RTMP cases")
    args = parser.parse_args()
    print(f"loopback, 1280x720 at {FPS} frames/s, {os.cpu_count()} cores, load average "
          f"{os.getloadavg()[0]:.1f}")
    protocols = args.protocols.split(",")
    for stream_format in ("mpegts", "h264"):
        if stream_format in protocols:
            measure(stream_format, args.seconds)
    for protocol in ("rtp", "tcp"):
        if protocol in protocols:
            measure_protocol(protocol, args.seconds)
    if "rtsp" in protocols:
        measure_rtsp(args.seconds, "tcp", args.rounds)
    if "rtsp-udp" in protocols:
        measure_rtsp(args.seconds, "udp", args.rounds)
    if "rtmp" in protocols:
        measure_rtmp(args.seconds, args.rounds)
    if args.soak > 0 and any(p in protocols for p in ("mpegts", "h264")):
        soak(args.soak)
    print(f"load average at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
