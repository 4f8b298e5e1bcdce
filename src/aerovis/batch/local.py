"""The local engine: worker processes for N cores, started with `spawn`, each running one task
at a time.

`--jobs N` means N cores busy, no more: a shared CI machine gets what it was asked for. With at
least N tasks that is N one-core workers (decoding inline, one FFmpeg thread, no OpenCV or
stage threads: `RunSettings.for_cores`); with fewer tasks than N, fewer workers that each get
N / tasks cores' threads, as a plain `aerovis detect` would use them, so one input on
`--jobs auto` runs as fast as the plain run.

Each worker gets the run's settings once and then tasks through its own pipe, and sends back
progress and the outcome. The driver watches every worker's pipe and process together, so a
worker that dies (killed, out of memory, a crash in native code) fails only the task it held:
a new worker takes its place and the other tasks go on. `spawn` rather than `fork`: a worker
starts from a fresh interpreter, holding none of the driver's threads, locks or open files.

Stopping: Ctrl-C reaches the workers from the terminal; the driver also sends each busy
worker SIGTERM (a `timeout` or systemd signal reaches only the driver). A worker finishes the
frame in hand and reports its task `interrupted`; one that has not answered after
`STOP_GRACE_S` is killed.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import threading
import time
from collections import deque
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from multiprocessing.process import BaseProcess
from types import FrameType

from aerovis.batch.engine import Event, Report
from aerovis.batch.settings import RunSettings
from aerovis.batch.tasks import Task, TaskOutcome, run_task

#: Seconds a stopping worker gets to finish its frame and report before it is killed.
STOP_GRACE_S = 10.0


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity, e.g. under taskset or a container)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


class _WorkerStop:
    """A worker's stop flag, set by SIGINT or SIGTERM."""

    def __init__(self) -> None:
        self.set = False

    def __call__(self) -> bool:
        return self.set

    def handle(self, signum: int, frame: FrameType | None) -> None:
        self.set = True


def _worker_main(connection: Connection, settings: RunSettings, cores: int) -> None:
    """A worker process for `cores` cores: run tasks from the pipe until told to end (None)."""
    import cv2

    from aerovis.allocator import keep_freed_buffers

    keep_freed_buffers()
    settings = settings.for_cores(cores)
    cv2.setNumThreads(settings.opencv_threads)
    stop = _WorkerStop()
    signal.signal(signal.SIGINT, stop.handle)
    signal.signal(signal.SIGTERM, stop.handle)

    def report(task_id: int, kind: str, value: int) -> None:
        connection.send(Report(task_id, kind, value))

    while True:
        try:
            task = connection.recv()
        except EOFError:  # the driver went away
            return
        if task is None:
            return
        stop.set = False
        connection.send(run_task(settings, task, report, stop))


@dataclass
class _Worker:
    process: BaseProcess
    connection: Connection
    cores: int = 1
    task: Task | None = None
    stop_sent_at: float | None = None


def cores_per_worker(free_cores: int, waiting_tasks: int) -> int:
    """Cores for a new worker: one, unless fewer tasks wait than cores are free (then the
    free cores are shared out among the tasks)."""
    if free_cores <= 0:
        return 0
    return max(1, free_cores // max(1, min(free_cores, waiting_tasks)))


class LocalEngine:
    """Runs tasks in spawned worker processes on this machine, keeping `jobs` cores busy.

    Tasks submitted together are shared out at the next `poll`, so that the cores a worker
    gets can depend on how many tasks there are."""

    def __init__(self, settings: RunSettings, jobs: int) -> None:
        self._settings = settings
        self._jobs = jobs
        self._context = multiprocessing.get_context("spawn")
        self._queue: deque[Task] = deque()
        self._workers: list[_Worker] = []
        self._stopping = False

    def _start_worker(self, cores: int) -> _Worker:
        mine, theirs = self._context.Pipe(duplex=True)
        process = self._context.Process(target=_worker_main,
                                        args=(theirs, self._settings, cores),
                                        name="aerovis-worker", daemon=True)
        # Started with Ctrl-C ignored, so that one pressed while the worker still imports does
        # not end it with a traceback; the worker installs its own handler once ready (the
        # driver also sends SIGTERM to stop it).
        if threading.current_thread() is not threading.main_thread():
            process.start()
        else:
            previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
            try:
                process.start()
            finally:
                signal.signal(signal.SIGINT, previous)
        theirs.close()
        worker = _Worker(process, mine, cores)
        self._workers.append(worker)
        return worker

    def submit(self, task: Task) -> None:
        self._queue.append(task)

    def worker_cores(self) -> list[int]:
        """The cores each live worker was started for (their sum is at most `jobs`)."""
        return [worker.cores for worker in self._workers]

    def _dispatch(self) -> None:
        if self._stopping:
            return
        while self._queue:
            idle = next((w for w in self._workers if w.task is None), None)
            if idle is None:
                free = self._jobs - sum(w.cores for w in self._workers)
                cores = cores_per_worker(free, len(self._queue))
                if cores == 0:
                    return
                idle = self._start_worker(cores)
            task = self._queue.popleft()
            idle.task = task
            idle.connection.send(task)

    def busy(self) -> bool:
        return bool(self._queue and not self._stopping) or any(
            w.task is not None for w in self._workers)

    def poll(self, timeout_s: float) -> list[Event]:
        self._dispatch()
        events: list[Event] = []
        waitables: list[object] = []
        for worker in self._workers:
            waitables += [worker.connection, worker.process.sentinel]
        ready = wait(waitables, timeout_s) if waitables else []  # type: ignore[arg-type]
        if not waitables:
            time.sleep(timeout_s)
        for worker in list(self._workers):
            if worker.connection in ready:
                events += self._receive(worker)
            if worker.process.sentinel in ready or not worker.process.is_alive():
                events += self._receive(worker)  # what it sent before it ended
                events += self._buried(worker)
        self._kill_overdue()
        self._dispatch()
        return events

    def _receive(self, worker: _Worker) -> list[Event]:
        events: list[Event] = []
        with contextlib.suppress(EOFError, OSError):
            while worker.connection.poll():
                message = worker.connection.recv()
                events.append(message)
                if isinstance(message, TaskOutcome):
                    worker.task = None
        return events

    def _buried(self, worker: _Worker) -> list[Event]:
        """A worker that ended: its task, if it held one, failed; a new worker replaces it
        (in `_dispatch`) when tasks are left."""
        worker.process.join(timeout=1.0)
        self._workers.remove(worker)
        worker.connection.close()
        if worker.task is None:
            return []
        code = worker.process.exitcode
        how = (f"killed by signal {-code} ({signal.Signals(-code).name})"
               if code is not None and code < 0 else f"exit code {code}")
        task, worker.task = worker.task, None
        if self._stopping and worker.stop_sent_at is not None:
            return [TaskOutcome(task.id, status="interrupted",
                                error="the worker was stopped before it reported")]
        return [TaskOutcome(task.id, status="failed",
                            error=f"the worker process died ({how}) while running "
                            f"{task.item.name}; run it alone to see why, or --resume to "
                            "retry it")]

    def stop(self) -> None:
        if self._stopping:
            return
        self._stopping = True
        self._queue.clear()
        now = time.monotonic()
        for worker in self._workers:
            if worker.task is not None and worker.process.pid is not None:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(worker.process.pid, signal.SIGTERM)
                worker.stop_sent_at = now

    def _kill_overdue(self) -> None:
        now = time.monotonic()
        for worker in self._workers:
            sent = worker.stop_sent_at
            if sent is not None and now - sent > STOP_GRACE_S and worker.process.is_alive():
                worker.process.kill()

    def close(self) -> None:
        for worker in self._workers:
            with contextlib.suppress(OSError, BrokenPipeError):
                if worker.task is None:
                    worker.connection.send(None)
        deadline = time.monotonic() + 5.0
        for worker in self._workers:
            if worker.task is not None:
                worker.process.kill()
            worker.process.join(timeout=max(0.1, deadline - time.monotonic()))
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join(timeout=1.0)
            worker.connection.close()
        self._workers.clear()
