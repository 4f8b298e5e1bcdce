"""A real RTSP server for the tests and the latency benchmark: GStreamer's gst-rtsp-server,
the library many IP cameras are built on, serving one stream at one path.

Run it with the SYSTEM python3 (it needs python3-gi and gir1.2-gst-rtsp-server-1.0 from
the distribution, which a venv does not see):

    /usr/bin/python3 tests/rtsp_server.py --port 8554 --path /live --clip clip.mp4
    /usr/bin/python3 tests/rtsp_server.py --port 8554 --user pilot --password s3cret --clip c.mp4
    /usr/bin/python3 tests/rtsp_server.py --port 8554 --audio-only
    /usr/bin/python3 tests/rtsp_server.py --port 8554 --relay-udp 5000   # MPEG-TS in on UDP

`--clip` serves an MP4 file's H.264 track (each client from its start, paced in real time,
then the end of stream); `--relay-udp PORT` serves the H.264 of the MPEG-TS that arrives on
a UDP port (samples/udp_send.py sends it; one shared live stream: what a camera does);
`--audio-only` serves a test tone and no video.
The server prints "ready" on stdout once it listens, and stops on SIGTERM or SIGINT.
"""

from __future__ import annotations

import argparse
import signal
import sys

import gi

gi.require_version("Gst", "1.0")
gi.require_version("GstRtspServer", "1.0")
from gi.repository import GLib, Gst, GstRtspServer  # noqa: E402

ROLE = "viewer"


def launch_line(args: argparse.Namespace) -> str:
    """The GStreamer pipeline that feeds the one stream (payloader named pay0)."""
    if args.audio_only:
        return ("( audiotestsrc is-live=true wave=sine ! audio/x-raw,rate=8000,channels=1 "
                "! audioconvert ! rtpL16pay name=pay0 pt=97 )")
    # No `config-interval`: GStreamer would insert SPS and PPS before every slice of a
    # keyframe, and a decoder rightly takes each as the start of a new picture. The file's
    # parameter sets go in the SDP; the relayed stream carries its own before each keyframe.
    if args.relay_udp:
        return (f"( udpsrc port={args.relay_udp} caps=video/mpegts,systemstream=true "
                "! tsdemux latency=0 ! h264parse ! rtph264pay name=pay0 pt=96 )")
    return (f"( filesrc location={args.clip} ! qtdemux ! h264parse "
            "! rtph264pay name=pay0 pt=96 )")


def require_basic_auth(server: GstRtspServer.RTSPServer, factory: GstRtspServer.RTSPMediaFactory,
                       user: str, password: str) -> None:
    """Only `user:password` (HTTP basic) may see the stream; others get 401 Unauthorized."""
    auth = GstRtspServer.RTSPAuth()
    token = GstRtspServer.RTSPToken()
    token.set_string("media.factory.role", ROLE)
    auth.add_basic(GstRtspServer.RTSPAuth.make_basic(user, password), token)
    server.set_auth(auth)
    permissions = GstRtspServer.RTSPPermissions()
    permissions.add_permission_for_role(ROLE, "media.factory.access", True)
    permissions.add_permission_for_role(ROLE, "media.factory.construct", True)
    factory.set_permissions(permissions)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--path", default="/live")
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--clip", help="an MP4 file with an H.264 track")
    source.add_argument("--relay-udp", type=int, metavar="PORT",
                        help="serve the H.264 of the MPEG-TS arriving on this UDP port")
    source.add_argument("--audio-only", action="store_true")
    parser.add_argument("--user")
    parser.add_argument("--password")
    args = parser.parse_args()

    Gst.init(None)
    server = GstRtspServer.RTSPServer()
    server.set_address("127.0.0.1")
    server.set_service(str(args.port))
    factory = GstRtspServer.RTSPMediaFactory()
    factory.set_launch(launch_line(args))
    factory.set_shared(bool(args.relay_udp or args.audio_only))
    if args.user:
        require_basic_auth(server, factory, args.user, args.password or "")
    server.get_mount_points().add_factory(args.path, factory)
    if server.attach(None) == 0:
        print(f"cannot listen on port {args.port}", file=sys.stderr)
        return 3
    loop = GLib.MainLoop()
    for signum in (signal.SIGTERM, signal.SIGINT):
        GLib.unix_signal_add(GLib.PRIORITY_DEFAULT, signum, lambda: loop.quit() or False)
    print("ready", flush=True)
    loop.run()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
