"""The `aerovis` command line: thin Typer commands over the library.

FFmpeg and OpenCV print their own diagnostics straight to stderr; silence them (unless the
user set these variables) so stderr carries aerovis's one-line messages only.
"""

import os

os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
os.environ.setdefault("OPENCV_LOG_LEVEL", "ERROR")
