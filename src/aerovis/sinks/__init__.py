"""Result sinks: JSON lines to a stream or a file."""
