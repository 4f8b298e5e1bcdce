"""The Ray engine: the same tasks as Ray remote functions, locally or on a cluster.

Without `--ray-address` aerovis starts a private Ray instance on this machine with the CPUs of
`--jobs` (it stops with the run); `--ray-address auto` joins the cluster this machine belongs
to (`ray start`, `RAY_ADDRESS`), `HOST:PORT` the head node's GCS, `ray://HOST:10001` through
Ray Client. Workers read the inputs by path, so every node must see them, and the pipeline's
and calibration's files, at the same paths (a shared or mounted filesystem: NFS, EFS, a
bucket mounted with FUSE); each task's lines come back to the driver through Ray's object
store and the driver writes the outputs and the manifest, exactly as with local workers.
Each task asks for one CPU and is not retried (a task whose worker died is `failed`;
`--resume` runs it again).
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import socket
import sys
import threading
from typing import Any
from urllib.parse import urlsplit

from aerovis.batch.engine import Event, Report
from aerovis.batch.settings import RunSettings
from aerovis.batch.tasks import Task, TaskOutcome, run_task
from aerovis.errors import ExitCode, StreamError, UsageError

RAY_INSTALL = "pip install 'aerovis[ray]'"
#: Seconds to reach a cluster's address before the run gives up (exit 4); the environment
#: variable below sets another bound.
CONNECT_TIMEOUT_S = 15.0
TIMEOUT_VARIABLE = "AEROVIS_RAY_CONNECT_TIMEOUT_S"


def connect_timeout_s() -> float:
    """The bound on reaching a cluster, from the environment if set there (a usage error if
    it is no positive number)."""
    text = os.environ.get(TIMEOUT_VARIABLE, "").strip()
    if not text:
        return CONNECT_TIMEOUT_S
    try:
        value = float(text)
    except ValueError:
        value = 0.0
    if not 0 < value < 3600:
        raise UsageError(f"{TIMEOUT_VARIABLE} must be seconds above 0 (got {text!r})",
                         f"unset it for the default of {CONNECT_TIMEOUT_S:g} s")
    return value


def import_ray() -> Any:
    """The `ray` module, or a usage error naming the extra to install."""
    try:
        import ray
    except ImportError:
        raise UsageError("--engine ray needs Ray, which is not installed",
                         f"install it with: {RAY_INSTALL} (or use --engine local)") from None
    return ray


def _host_port(address: str) -> tuple[str, int] | None:
    """Host and port of `HOST:PORT` or `ray://HOST:PORT`; None for `auto`."""
    if address == "auto":
        return None
    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    try:
        port = parts.port
    except ValueError:
        port = None
    if not parts.hostname or port is None:
        raise UsageError(f"--ray-address {address!r} is not auto, HOST:PORT or ray://HOST:PORT",
                         "give the head node's address, e.g. --ray-address 10.0.0.5:6379")
    return parts.hostname, port


def check_reachable(address: str, timeout_s: float) -> None:
    """Refuse, within `timeout_s`, an address where nothing accepts a connection (exit 4)."""
    target = _host_port(address)
    if target is None:
        return
    try:
        with socket.create_connection(target, timeout=timeout_s):
            pass
    except OSError as exc:
        reason = "timed out" if isinstance(exc, TimeoutError) else (exc.strerror or str(exc))
        raise StreamError(f"cannot reach the Ray cluster at {address}: {reason}",
                          "check the head node's address and port (`ray status` on it), "
                          "or drop --ray-address to run on this machine") from None


def _give_up(address: str, timeout_s: float) -> None:
    """The watchdog's end of a connection that hangs: one line, exit 4, nothing written."""
    print(f"aerovis: error: cannot reach the Ray cluster at {address}: no answer in "
          f"{timeout_s:g} s; check the address and that the cluster is up (`ray status`)",
          file=sys.stderr, flush=True)
    os._exit(int(ExitCode.STREAM))


def _remote_task(settings: RunSettings, task: Task) -> TaskOutcome:
    """What a Ray worker runs: one task, its lines returned to the driver."""
    import cv2

    settings = settings.for_cores(1)  # a Ray task holds one CPU
    cv2.setNumThreads(settings.opencv_threads)
    return run_task(settings, task, lambda task_id, kind, value: None)


class RayEngine:
    """Runs tasks as Ray remote functions, one CPU each."""

    def __init__(self, settings: RunSettings, address: str | None, cpus: int) -> None:
        self._ray = import_ray()
        self._connect(address, cpus)
        self._settings_ref = self._ray.put(settings)
        self._remote = self._ray.remote(num_cpus=1, max_retries=0)(_remote_task)
        self._running: dict[Any, Task] = {}
        self._stopping = False

    def _connect(self, address: str | None, cpus: int) -> None:
        ray = self._ray
        options: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                   "logging_level": logging.ERROR, "configure_logging": True}
        timeout_s = connect_timeout_s()
        if address is None:
            # A private instance listens on loopback only: nothing outside this machine.
            options.update(num_cpus=cpus, _node_ip_address="127.0.0.1")
        else:
            check_reachable(address, timeout_s)
        where = address or "this machine"
        # Ray must be initialised on the main thread (its calls from other threads end the
        # process), so a cluster that accepts the connection but never answers is bounded by
        # a watchdog: it prints the one line and ends the run with exit 4.
        watchdog = None
        if address is not None:
            watchdog = threading.Timer(timeout_s, _give_up, args=(address, timeout_s))
            watchdog.daemon = True
            watchdog.start()
        # ray.init replaces the SIGTERM handler with one that exits at once; the run's own
        # (stop after the frame in hand, mark inputs interrupted) is put back afterwards.
        handlers = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
        try:
            ray.init(address=address, **options)
        except SystemExit as exc:  # Ray's own handler got a SIGTERM while Ray started
            if exc.code == signal.SIGTERM:
                from aerovis.cli.console import Terminated

                raise Terminated from None
            raise
        except Exception as exc:
            message = " ".join(str(exc).split())[:300]
            raise StreamError(f"cannot start or join Ray at {where}: {message}",
                              "check the address (`ray status` on the head node)") from None
        finally:
            if watchdog is not None:
                watchdog.cancel()
            for signum, handler in handlers.items():
                if handler is not None:
                    signal.signal(signum, handler)

    def submit(self, task: Task) -> None:
        if self._stopping:
            return
        self._running[self._remote.remote(self._settings_ref, task)] = task

    def busy(self) -> bool:
        return bool(self._running)

    def poll(self, timeout_s: float) -> list[Event]:
        if not self._running:
            return []
        ray = self._ray
        refs = list(self._running)
        ready, _ = ray.wait(refs, num_returns=1, timeout=timeout_s)
        if ready:
            ready, _ = ray.wait(refs, num_returns=len(refs), timeout=0)
        events: list[Event] = []
        for ref in ready:
            task = self._running.pop(ref)
            outcome = self._outcome(ref, task)
            events += [Report(task.id, "frames", outcome.frames), outcome]
        return events

    def _outcome(self, ref: Any, task: Task) -> TaskOutcome:
        ray = self._ray
        try:
            return ray.get(ref)
        except ray.exceptions.TaskCancelledError:
            return TaskOutcome(task.id, status="interrupted", error="stopped by a signal")
        except ray.exceptions.RayError as exc:
            first = " ".join(str(exc).split())[:200]
            return TaskOutcome(task.id, status="failed",
                               error=f"the Ray task for {task.item.name} failed: {first}; "
                               "--resume retries it")

    def stop(self) -> None:
        if self._stopping:
            return
        self._stopping = True
        for ref in self._running:
            with contextlib.suppress(Exception):
                self._ray.cancel(ref)

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._ray.shutdown()
