"""Batch runs: one JSON-lines file per input in an output folder, written by worker processes
(or Ray tasks), with a manifest that makes a run resumable and long videos split in chunks.

The driver (`driver.py`) expands the inputs, names their outputs, plans the tasks, hands them
to an engine (`local.py`: a pool of spawned processes; `ray_engine.py`: Ray tasks) and writes
the outputs and the manifest. Each task (`tasks.py`) builds its own pipeline runner from the
run's settings and re-resolves its source from the input's path.
"""
