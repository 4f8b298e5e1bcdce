"""Result sinks: JSON lines to a stream, a file or UDP; annotated frames to an MP4, an image
folder or a live stream (the frame sinks, see `frames.py`)."""
