"""`aerovis detect`: run a pipeline over inputs and write JSON lines."""

from __future__ import annotations

import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from pathlib import Path
from types import FrameType
from typing import Any

import typer

from aerovis.batch.driver import BatchRequest
from aerovis.batch.local import available_cores
from aerovis.batch.settings import RunSettings
from aerovis.calibration import Calibration, load_calibration
from aerovis.cli.batch import (
    batch_exit_code,
    check_batch_options,
    parse_chunk_frames,
    parse_jobs,
    refuse_with_out_dir,
    run_batch,
)
from aerovis.cli.console import (
    Messages,
    Terminated,
    error,
    profile_table,
    silence_stdout,
)
from aerovis.cli.progress import PlainProgress, TerminalProgress, plain_interval_s
from aerovis.distance import DistanceOf, constant_distance, load_distance_log
from aerovis.errors import ExitCode, UsageError
from aerovis.outputs import (
    is_stdout,
    refuse_outputs_that_are_inputs,
    refuse_unwritable_outputs,
)
from aerovis.pipeline.loader import PipelineSpec, labels_emitted, load_pipeline_file
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.pipeline.shipped import DEFAULT_PIPELINE, resolve_pipeline
from aerovis.run import RunStats, Sink, run_detect
from aerovis.schemes import lower_scheme
from aerovis.sinks.annotate import open_annotate_sink
from aerovis.sinks.events_only import EventsOnly
from aerovis.sinks.jsonl import JsonlSink
from aerovis.sinks.mavlink import MavlinkSink, is_mavlink
from aerovis.sinks.udp import UdpSink
from aerovis.sources.base import FrameSelection
from aerovis.sources.resolve import (
    StreamOptions,
    check_protocol_options,
    files_read,
    is_live_input,
    resolve_inputs,
)
from aerovis.sources.rtsp import TRANSPORTS
from aerovis.sources.udp import POLICIES


class _StopFlag:
    """Ctrl-C (SIGINT) or SIGTERM (`timeout`, systemd, docker, CI runners) asks the loop to
    stop after the frame in hand; a second signal aborts at once."""

    def __init__(self) -> None:
        self.signal: int | None = None

    def __call__(self) -> bool:
        return self.signal is not None

    def handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signal is not None:
            raise Terminated if signum == signal.SIGTERM else KeyboardInterrupt
        self.signal = signum

    def exit_code(self) -> ExitCode:
        """130 after Ctrl-C, 143 after SIGTERM: 128 + the signal, as shells report it."""
        return ExitCode.TERMINATED if self.signal == signal.SIGTERM else ExitCode.INTERRUPTED

    def describe(self) -> str:
        return "terminated by SIGTERM" if self.signal == signal.SIGTERM else "interrupted"


@contextmanager
def _stop_on_signals(flag: _StopFlag) -> Iterator[None]:
    stopping = (signal.SIGINT, signal.SIGTERM)
    previous = {signum: signal.signal(signum, flag.handle) for signum in stopping}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def detect(
    inputs: list[str] = typer.Argument(
        ..., metavar="INPUT",
        help="Video files, images, folders of images, quoted globs, or live streams (udp://, "
        "rtp://, tcp://, rtsp://, rtmp://: see the README).",
    ),
    pipeline: str = typer.Option(
        DEFAULT_PIPELINE, "--pipeline", "-p",
        help="A shipped pipeline name (see `aerovis pipelines`) or a YAML file.",
    ),
    out: list[str] = typer.Option(
        [], "--out", "-o",
        help="Write JSON lines to this file instead of stdout (`-` is stdout); "
        "udp://HOST:PORT sends each line as a datagram as well. Repeatable. An output that "
        "is one of the inputs is refused.",
    ),
    start: int = typer.Option(0, "--start", min=0, help="Skip the first N frames of each input."),
    max_frames: int | None = typer.Option(
        None, "--max-frames", min=1, help="Process at most N frames of each input."
    ),
    stride: int = typer.Option(1, "--stride", min=1, help="Process every N-th frame."),
    calibration: Path | None = typer.Option(
        None, "--calibration", "-c", help="Camera calibration YAML for the metric stages."
    ),
    distance: float | None = typer.Option(
        None, "--distance", help="Camera-to-wall distance in metres, for every frame."
    ),
    distance_log: Path | None = typer.Option(
        None, "--distance-log",
        help="CSV or JSON lines of `t` (s) or `frame` with `distance_m`, e.g. a sonar log.",
    ),
    distance_tolerance: float | None = typer.Option(
        None, "--distance-tolerance", min=0,
        help="How far (s or frames) a log entry may be from a frame [default: 0.5 s, 15 frames].",
    ),
    stream_format: str = typer.Option(
        "auto", "--format",
        help="Live udp:// input: auto, h264 (raw, Tello-style), h265 (raw) or mpegts.",
    ),
    codec: str | None = typer.Option(
        None, "--codec", help="Live rtp:// or tcp:// input: h264 (the default) or h265."
    ),
    rtp_payload_type: int | None = typer.Option(
        None, "--rtp-payload-type", min=0, max=127,
        help="Live rtp:// input: the RTP payload type of the video [default: 96, as PX4 and "
        "QGroundControl use].",
    ),
    sdp: Path | None = typer.Option(
        None, "--sdp", metavar="FILE",
        help="Live rtp:// input: the sender's SDP file (payload type, codec, SPS/PPS), e.g. "
        "from `ffmpeg -f rtp -sdp_file`.",
    ),
    framing: str = typer.Option(
        "raw", "--framing",
        help="Live tcp:// input: raw (an H.264/H.265 byte stream) or pave (the AR.Drone "
        "2.0's PaVE frames, tcp://192.168.1.1:5555).",
    ),
    rtsp_transport: str = typer.Option(
        "tcp", "--rtsp-transport",
        help="rtsp:// input: tcp (RTP on the RTSP connection: passes Wi-Fi links, NAT and "
        "firewalls) or udp (RTP on UDP ports of its own).",
    ),
    live: str | None = typer.Option(
        None, "--live",
        help="Live input: `latest` (newest frame, skipped ones counted) or `every`.",
    ),
    timeout: float = typer.Option(
        10.0, "--timeout", min=0.1, max=3600,
        help="Live input: seconds to wait for video before it is lost.",
    ),
    reconnect: int = typer.Option(
        0, "--reconnect", min=0, help="Live input: times to listen again after a loss (backoff)."
    ),
    annotate: str | None = typer.Option(
        None, "--annotate", rich_help_panel="Annotated output",
        help="Also draw what was seen: a video input into this .mp4 (H.264), images into this "
        "folder (same names), or udp://HOST:PORT as a live MPEG-TS stream (ffplay, VLC).",
    ),
    annotate_scale: float = typer.Option(
        1.0, "--annotate-scale", rich_help_panel="Annotated output",
        help="Shrink the annotated frames by this factor, e.g. 0.5.",
    ),
    events_only: bool = typer.Option(
        False, "--events-only",
        help="Write only event records (from an `events` stage), not one record per frame.",
    ),
    mavlink_target: str | None = typer.Option(
        None, "--mavlink-target", metavar="LABEL",
        help="With --out mavlink:...: send LANDING_TARGET and NAMED_VALUE_FLOAT for this label.",
    ),
    hfov_deg: float | None = typer.Option(
        None, "--hfov-deg", min=1.0, max=179.0,
        help="Camera's horizontal field of view, degrees: angles without a calibration.",
    ),
    profile: bool = typer.Option(False, "--profile", help="Print time per stage on stderr."),
    quiet: bool = typer.Option(
        False, "--quiet", "-q",
        help="No progress, warnings or summary. Progress is a bar on a terminal, otherwise a "
        "line every AEROVIS_PROGRESS_INTERVAL_S seconds (10).",
    ),
    verbose: bool = typer.Option(False, "--verbose", "-v", help="Also print the pipeline used."),
    out_dir: Path | None = typer.Option(
        None, "--out-dir", metavar="DIR", rich_help_panel="Batch",
        help="Write one JSON-lines file per input into this folder (created if missing), "
        "with DIR/manifest.jsonl; files only, no --out or --annotate.",
    ),
    jobs: str | None = typer.Option(
        None, "--jobs", "-j", metavar="N|auto", rich_help_panel="Batch",
        help="Cores for --out-dir: N keeps N cores busy (one worker process a core; fewer "
        "inputs than N share the cores out); 0 or auto: every core [default: auto].",
    ),
    resume: bool = typer.Option(
        False, "--resume", rich_help_panel="Batch",
        help="Skip inputs the manifest has done (same size, mtime, pipeline and options, "
        "output complete); redo the rest.",
    ),
    chunk_frames: str | None = typer.Option(
        None, "--chunk-frames", metavar="K|auto", rich_help_panel="Batch",
        help="Split each video into pieces of K frames run by different workers and joined "
        "in order (pipelines without state across frames); auto: about two pieces a core "
        "over all the videos, none under 300 frames.",
    ),
    engine: str = typer.Option(
        "local", "--engine", metavar="local|ray", rich_help_panel="Batch",
        help="local (worker processes) or ray (Ray tasks; pip install 'aerovis[ray]').",
    ),
    ray_address: str | None = typer.Option(
        None, "--ray-address", metavar="auto|HOST:PORT", rich_help_panel="Batch",
        help="With --engine ray: auto or HOST:PORT of a running cluster [default: a private "
        "Ray on this machine with --jobs CPUs].",
    ),
) -> None:
    """Run a pipeline over each INPUT and write one JSON line per frame.

    Every processed frame gives a record, with an empty `detections` list where nothing was
    found. Exit 0 when all inputs were read, 3 when one could not be (the records of the
    others, and of the frames before the break, are complete), 4 when a live stream was lost
    (or ended: UDP cannot tell) before --max-frames, 130 after Ctrl-C and 143 after SIGTERM
    (the frame in hand is finished and the summary printed).
    """
    messages = Messages(quiet=quiet)
    inputs, out = [lower_scheme(i) for i in inputs], [lower_scheme(o) for o in out]
    annotate = lower_scheme(annotate) if annotate is not None else None
    check_batch_options(out_dir, jobs, resume, chunk_frames, engine, ray_address)
    if out_dir is not None:
        refuse_with_out_dir(out, annotate)
    if mavlink_target is not None and not any(is_mavlink(o) for o in out):
        raise UsageError("--mavlink-target needs a MAVLink output",
                         "add --out mavlink:udpout:HOST:PORT (or mavlink:tcp:..., a serial port)")
    distance_of = _distance_source(distance, distance_log, distance_tolerance)
    camera = load_calibration(calibration) if calibration else None
    spec = load_pipeline_file(resolve_pipeline(pipeline), calibration=camera, hfov_deg=hfov_deg)
    for warning in spec.warnings:
        messages.warn(warning)
    if mavlink_target is not None:
        _check_angles(spec, camera is not None or hfov_deg is not None)
        labels = labels_emitted(spec)
        if labels is not None and mavlink_target not in labels:
            messages.warn(f"--mavlink-target {mavlink_target!r}: pipeline {spec.name} emits no "
                          f"such label (it emits: {', '.join(sorted(labels)) or 'none'}), so "
                          "nothing will be sent; check the spelling")
    if events_only and not any(stage.name == "events" for stage in spec.stages):
        raise UsageError(f"--events-only: pipeline {spec.name} has no events stage, so there "
                         "would be nothing to write",
                         "use a pipeline with an `events` stage (red-obstacle, ...) or drop "
                         "--events-only")
    _refuse_unsupported_urls(out, annotate)
    if verbose:
        messages.info(f"pipeline {spec.name} ({spec.path}): "
                      + " -> ".join(s.name for s in spec.stages))
    selection = FrameSelection(start=start, stride=stride, max_frames=max_frames)
    if live is not None and live not in POLICIES:
        raise UsageError(f"unknown --live policy {live!r}", "use latest or every")
    if live is not None and not any(is_live_input(i) for i in inputs):
        raise UsageError("--live is for live inputs (udp://, rtp://, tcp://, rtsp://, rtmp://)",
                         "a file's frames are all read in order; drop --live")
    if rtsp_transport not in TRANSPORTS:
        raise UsageError(f"unknown --rtsp-transport {rtsp_transport!r}", "use tcp or udp")
    stream = StreamOptions(stream_format=stream_format, policy=live or "latest",  # type: ignore[arg-type]
                           timeout_s=timeout, reconnect=reconnect, codec=codec,
                           rtp_payload_type=rtp_payload_type, sdp=sdp, framing=framing,
                           rtsp_transport=rtsp_transport)  # type: ignore[arg-type]
    check_protocol_options(inputs, stream)  # before a batch too: an option that does nothing
    if out_dir is not None:
        _check_distance_is_used(spec, distance_of, camera, messages)
        settings = RunSettings.of(
            pipeline, calibration=_absolute(calibration), hfov_deg=hfov_deg, distance_m=distance,
            distance_log=_absolute(distance_log), distance_tolerance=distance_tolerance,
            start=start, stride=stride, max_frames=max_frames, events_only=events_only,
            profile=profile)
        raise typer.Exit(_run_batch(out_dir, inputs, spec, settings, jobs, resume,
                                    chunk_frames, engine, ray_address, messages))
    sources = resolve_inputs(inputs, selection, messages.warn, stream, status=messages.info)
    _check_distance_is_used(spec, distance_of, camera, messages)
    read = [*files_read(sources),
            *(p for p in (spec.path, calibration, distance_log, sdp) if p)]
    files_out = [("--out", Path(o)) for o in out
                 if not o.startswith("udp://") and not is_stdout(o) and not is_mavlink(o)]
    if annotate is not None and not annotate.startswith("udp://"):
        files_out.append(("--annotate", Path(annotate)))
    refuse_outputs_that_are_inputs(files_out, read)
    refuse_unwritable_outputs([(o, p) for o, p in files_out if o == "--out"])
    # The annotation target is opened first: a refused one must not have truncated --out.
    sinks: list[Any] = []
    if annotate is not None:
        sinks.append(open_annotate_sink(annotate, sources, annotate_scale, report=messages.info))
    try:
        sinks[:0] = _open_sinks(out, messages, events_only, mavlink_target)
    except BaseException:
        _close_all(sinks)
        raise
    runner = PipelineRunner(spec, profile=profile, distance_of=distance_of)
    stop = _StopFlag()
    bar = _progress(messages, [source.expected_frames() for source in sources])
    try:
        with _stop_on_signals(stop), bar or nullcontext():
            stats = run_detect(runner, sources, sinks, progress=bar, warn=messages.warn,
                               stop_requested=stop, fail=error)
    except BrokenPipeError:
        # The reader went away (`| head`): what it wanted was written; end quietly.
        silence_stdout()
        raise typer.Exit(ExitCode.OK) from None
    finally:
        _close_all(sinks)
    if profile:
        print(profile_table(runner.timings, stats.frames, stats.seconds), file=sys.stderr)
    for warning, frames in runner.warnings.items():
        messages.warn(f"{frames} frame(s): {warning}")
    _summarise(stats, messages, stop)
    raise typer.Exit(_exit_code(stats, stop))


def _absolute(path: Path | None) -> str | None:
    return None if path is None else str(path.resolve())


def _run_batch(out_dir: Path, inputs: list[str], spec: PipelineSpec, settings: RunSettings,
               jobs: str | None, resume: bool, chunk_frames: str | None, engine: str,
               ray_address: str | None, messages: Messages) -> int:
    """--out-dir: the inputs in parallel, one output each (see aerovis.batch)."""
    workers = parse_jobs(jobs) if jobs is not None else available_cores()
    request = BatchRequest(
        out_dir=out_dir, inputs=inputs, settings=settings, jobs=workers, resume=resume,
        chunk_frames=parse_chunk_frames(chunk_frames), engine=engine, ray_address=ray_address,
        stateful_stages=tuple(stage.name for stage in spec.stages if stage.stateful),
        pipeline_name=spec.name)
    stop = _StopFlag()
    with _stop_on_signals(stop):
        result = run_batch(request, messages, plain_interval_s(), stop, settings.profile)
    return batch_exit_code(result, stop.exit_code())


def _progress(
    messages: Messages, totals: list[int | None]
) -> TerminalProgress | PlainProgress | None:
    """A bar on a terminal, a plain line every so often in a log, nothing with -q."""
    if messages.quiet:
        return None
    interval_s = plain_interval_s()
    if messages.wants_progress():
        return TerminalProgress(messages.console, totals)
    return PlainProgress(totals, interval_s)


def _refuse_unsupported_urls(outs: list[str], annotate: str | None) -> None:
    """An output that looks like a URL but is neither udp:// nor mavlink: would otherwise be
    taken for a file path (tcp://h:1 as the folder tcp:)."""
    named = [("--out", o) for o in outs] + ([("--annotate", annotate)]
                                            if annotate is not None else [])
    for option, target in named:
        if not target.strip():
            raise UsageError(f"{option} is empty", "give a file name, - (stdout) or a URL")
        if "://" in target and not target.startswith("udp://") and not is_mavlink(target):
            scheme = target.split("://", 1)[0]
            raise UsageError(f"unsupported {option} {target!r}: aerovis does not send to "
                             f"{scheme}://",
                             "give a file, - (stdout), udp://HOST:PORT or mavlink:udpout:HOST:PORT"
                             if option == "--out" else "give a file, a folder or udp://HOST:PORT")


def _open_sinks(outs: list[str], messages: Messages, events_only: bool = False,
                mavlink_target: str | None = None) -> list[Sink]:
    """File sinks (and `-`, stdout) replace stdout; udp:// and mavlink: sinks send beside
    whichever is used. MAVLink opens first, so that a bad address leaves any output file
    untouched."""
    links: list[Sink] = [MavlinkSink(o, mavlink_target, messages.warn)
                         for o in outs if is_mavlink(o)]
    datagrams = [UdpSink(o, messages.warn) for o in outs if o.startswith("udp://")]
    named = [o for o in outs if not o.startswith("udp://") and not is_mavlink(o)]
    if named.count("-") > 1:
        raise UsageError("--out - (stdout) is named twice", "give each output once")
    files = [JsonlSink(sys.stdout) if is_stdout(o) else JsonlSink.to_file(Path(o))
             for o in named]
    lines: list[Sink] = [*(files or [JsonlSink(sys.stdout)]), *datagrams]
    if events_only:
        lines = [EventsOnly(sink) for sink in lines]
    return [*lines, *links]


def _check_angles(spec: PipelineSpec, camera_known: bool) -> None:
    """LANDING_TARGET carries angles: the pipeline must compute them."""
    if not any(stage.name == "steering" for stage in spec.stages):
        raise UsageError(f"--mavlink-target: pipeline {spec.name} computes no angles",
                         "add a `steering` stage after the detector (see `aerovis stages`)")
    if not camera_known:
        raise UsageError("--mavlink-target needs the camera's angles",
                         "give --calibration FILE or --hfov-deg DEGREES")


def _check_distance_is_used(
    spec: PipelineSpec, distance_of: DistanceOf | None, camera: Calibration | None,
    messages: Messages,
) -> None:
    """A distance no stage uses would silently give no metric fields: refuse it without a
    calibration (the likely slip), warn with one (the pipeline has no metric stage)."""
    if distance_of is None or any(stage.uses_distance() for stage in spec.stages):
        return
    if camera is None:
        raise UsageError(
            f"--distance and --distance-log need a calibration: pipeline {spec.name!r} gives "
            "no metric fields without one",
            "pass --calibration FILE (from `aerovis calibrate`), or drop the distance",
        )
    messages.warn(f"pipeline {spec.name!r} has no stage that works in metres; the distance "
                  "is not used")
def _close_all(sinks: list[Any]) -> None:
    """Close every sink, even when one fails; the first failure is raised afterwards."""
    failure: BaseException | None = None
    for sink in sinks:
        try:
            sink.close()
        except Exception as exc:
            failure = failure or exc
    if failure is not None:
        raise failure


def _distance_source(
    distance: float | None, log: Path | None, tolerance: float | None
) -> DistanceOf | None:
    if distance is not None and log is not None:
        raise UsageError("give --distance or --distance-log, not both")
    if distance is not None:
        return constant_distance(distance)
    if log is not None:
        return load_distance_log(log, tolerance)
    return None


def _summarise(stats: RunStats, messages: Messages, stop: _StopFlag) -> None:
    if stats.streams_lost and not stats.frames:
        return  # a stream that never gave a frame: its error line says all there is
    rate = stats.frames / stats.seconds if stats.seconds > 0 else 0.0
    messages.info(
        f"{stats.frames} frames, {stats.frames_with_detections} with detections "
        f"({stats.detections} in all), "
        + (f"{stats.events} event(s), " if stats.events else "")
        + f"{stats.seconds:.2f} s, {rate:.1f} frames/s"
        + (f" ({stop.describe()})" if stats.interrupted else "")
    )


def _exit_code(stats: RunStats, stop: _StopFlag) -> int:
    if stats.interrupted:
        return stop.exit_code()
    if stats.streams_lost:
        return ExitCode.STREAM
    if stats.read_failures:
        return ExitCode.INPUT
    return ExitCode.OK
