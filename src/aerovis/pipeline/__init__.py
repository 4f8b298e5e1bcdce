"""Pipeline files: loading, validation, shipped pipelines, and running stages per frame."""
