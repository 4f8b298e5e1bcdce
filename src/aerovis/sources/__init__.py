"""Frame sources: video files, images, folders and globs."""
