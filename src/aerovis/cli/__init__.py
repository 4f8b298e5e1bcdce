"""The `aerovis` command line: thin Typer commands over the library.

FFmpeg and OpenCV print their own diagnostics straight to stderr; silence them (unless the
user set these variables) so stderr carries aerovis's one-line messages only.
"""

import os

os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
# Not even ERROR: for a file it cannot open OpenCV logs `[ERROR:0@0.5] ... cap_ffmpeg_impl.hpp`
# lines beside aerovis's own line saying the same (found by benchmarks/fuzz_long.py).
os.environ.setdefault("OPENCV_LOG_LEVEL", "SILENT")
