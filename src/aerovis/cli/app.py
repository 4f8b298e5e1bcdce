"""The Typer application and `main()`, which maps every failure to one line and an exit code."""

from __future__ import annotations

import os
import sys
import traceback

import typer

from aerovis import __version__
from aerovis.cli import annotate, calibrate, detect, info, report
from aerovis.cli.console import error, silence_stdout
from aerovis.errors import AerovisError, ExitCode


def _click_usage_error() -> type[Exception]:
    """Click's UsageError, which recent Typer releases vendor instead of importing click."""
    return next(c for c in typer.BadParameter.__mro__ if c.__name__ == "UsageError")


UsageErrorFromClick = _click_usage_error()

app = typer.Typer(
    name="aerovis",
    help="Drone-camera vision pipelines declared in YAML, writing one JSON line per frame.",
    no_args_is_help=True,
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
app.command("models")(info.models)


def main(argv: list[str] | None = None) -> None:
    """Entry point of the `aerovis` script: run a command, exit with its documented code."""
    command = typer.main.get_command(app)
    try:
        code = command.main(args=argv, prog_name="aerovis", standalone_mode=False)
    except UsageErrorFromClick as exc:
        ctx = getattr(exc, "ctx", None)
        where = f" (see `{ctx.command_path} --help`)" if ctx else ""
        error(f"{exc.format_message()}{where}")  # type: ignore[attr-defined]
        code = ExitCode.USAGE
    except typer.Abort:
        code = ExitCode.INTERRUPTED
    except AerovisError as exc:
        error(exc.one_line())
        code = exc.exit_code
    except KeyboardInterrupt:
        error("interrupted")
        code = ExitCode.INTERRUPTED
    except BrokenPipeError:
        silence_stdout()
        code = ExitCode.OK
    except Exception as exc:
        if os.environ.get("AEROVIS_DEBUG"):
            traceback.print_exc()
        error(f"internal error: {type(exc).__name__}: {exc} "
              "(set AEROVIS_DEBUG=1 for the traceback and please report it)")
        code = ExitCode.INTERNAL
    sys.exit(int(code or 0))
