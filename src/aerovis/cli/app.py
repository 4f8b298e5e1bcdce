"""The Typer application and `main()`, which maps every failure to one line and an exit code."""

from __future__ import annotations

import errno
import os
import signal
import sys
import threading
import traceback
from types import FrameType

import typer

from aerovis import __version__
from aerovis.allocator import keep_freed_buffers
from aerovis.cli import annotate, calibrate, detect, info, models, report
from aerovis.cli import eval as eval_cli
from aerovis.cli import tune as tune_cli
from aerovis.cli.console import Terminated, error, silence_stdout
from aerovis.errors import AerovisError, ExitCode, OutputError


def _click_usage_error() -> type[Exception]:
    """Click's UsageError, which recent Typer releases vendor instead of importing click."""
    return next(c for c in typer.BadParameter.__mro__ if c.__name__ == "UsageError")


UsageErrorFromClick = _click_usage_error()

app = typer.Typer(
    name="aerovis",
    help="Drone-camera vision pipelines declared in YAML, writing one JSON line per frame.",
    add_completion=False,
    pretty_exceptions_enable=False,
    # Plain help at a fixed width: the same text in a terminal, a pipe and cli/reference.md.
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"], "terminal_width": 100,
                      "max_content_width": 100},
)


def _version(value: bool) -> None:
    if value:
        print(f"aerovis {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """Drone-camera vision pipelines declared in YAML, writing one JSON line per frame."""


app.command("detect")(detect.detect)
app.command("annotate")(annotate.annotate)
app.command("report")(report.report)
app.command("calibrate")(calibrate.calibrate)
app.command("validate")(info.validate)
app.command("stages")(info.stages)
app.command("pipelines")(info.pipelines)
app.add_typer(models.app, name="models")
app.command("eval")(eval_cli.eval_command)
app.command("tune")(tune_cli.tune)


def _raise_terminated(signum: int, frame: FrameType | None) -> None:
    """SIGTERM outside a command's own handling (detect stops after the frame in hand)."""
    raise Terminated


#: errno values that mean the output cannot take more data: the user's disk, not a bug.
_OUTPUT_FULL = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})


def _run(command: typer.core.TyperGroup, args: list[str]) -> int:
    """The command's exit code; stdout is flushed here so that a full disk is reported."""
    code = command.main(args=args, prog_name="aerovis", standalone_mode=False)
    sys.stdout.flush()
    return int(code or 0)


def main(argv: list[str] | None = None) -> None:
    """Entry point of the `aerovis` script: run a command, exit with its documented code."""
    if hasattr(signal, "SIGXFSZ"):
        # Over a file-size limit (ulimit -f) a write then fails with EFBIG, reported as a
        # full disk (exit 3), instead of the signal killing the process mid-line.
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    keep_freed_buffers()
    command = typer.main.get_command(app)
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _raise_terminated) if in_main_thread else None
    args = sys.argv[1:] if argv is None else list(argv)
    try:
        # Plain `aerovis` asks what it can do: the help, on stdout, exit 0.
        code = _run(command, args or ["--help"])  # type: ignore[arg-type]
    except UsageErrorFromClick as exc:
        ctx = getattr(exc, "ctx", None)
        where = f" (see `{ctx.command_path} --help`)" if ctx else ""
        error(f"{exc.format_message()}{where}")  # type: ignore[attr-defined]
        code = ExitCode.USAGE
    except typer.Abort:
        code = ExitCode.INTERRUPTED
    except AerovisError as exc:
        if isinstance(exc, OutputError):
            silence_stdout()  # what could not be written must not fail again at exit
        error(exc.one_line())
        code = exc.exit_code
    except KeyboardInterrupt:
        error("interrupted")
        code = ExitCode.INTERRUPTED
    except Terminated:
        error("terminated by SIGTERM")
        code = ExitCode.TERMINATED
    except BrokenPipeError:
        silence_stdout()
        code = ExitCode.OK
    except OSError as exc:
        if exc.errno not in _OUTPUT_FULL:
            code = _internal_error(exc)
        else:
            silence_stdout()
            error(f"cannot write the output: {exc.strerror}; free some space or write "
                  "elsewhere")
            code = ExitCode.OUTPUT
    except Exception as exc:
        code = _internal_error(exc)
    finally:
        if in_main_thread and previous is not None:
            signal.signal(signal.SIGTERM, previous)
    sys.exit(int(code or 0))


def _internal_error(exc: Exception) -> ExitCode:
    if os.environ.get("AEROVIS_DEBUG"):
        traceback.print_exc()
    error(f"internal error: {type(exc).__name__}: {exc} "
          "(set AEROVIS_DEBUG=1 for the traceback and please report it)")
    return ExitCode.INTERNAL
