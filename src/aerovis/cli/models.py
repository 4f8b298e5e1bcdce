"""`aerovis models`: the model profiles and their files; `models fetch` and `models install`."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import typer
from rich.progress import BarColumn, DownloadColumn, Progress, TransferSpeedColumn

from aerovis.cli.console import Messages
from aerovis.detectors import fetch as store_ops
from aerovis.detectors.profile import ModelProfile, load_profile, obtain_hint, resolve_file
from aerovis.detectors.store import describe_search_path
from aerovis.errors import PipelineError

app = typer.Typer(
    help="The model profiles for dnn_detect, whether their files are found, and getting them.",
    invoke_without_command=True,
    no_args_is_help=False,
)


def _file_state(profile: ModelProfile) -> dict[str, Any]:
    """Whether the profile's model (and config) files are found, where, or how to get them."""
    try:
        path = resolve_file(profile.model, Path.cwd(), profile, "model file")
        config = resolve_file(profile.config, Path.cwd(), profile, "config file") \
            if profile.config else None
    except PipelineError:
        hint = obtain_hint(profile)
        if not profile.model.startswith("package:") and profile.download is None:
            hint = ("give model: and config: in the pipeline, or put the files in a folder on "
                    "AEROVIS_MODELS")
        return {"found": False, "path": None, "config_path": None, "how": hint}
    return {"found": True, "path": str(path), "config_path": str(config) if config else None,
            "how": None}


def profile_rows() -> list[dict[str, Any]]:
    """Each shipped profile with where its files are, as plain data."""
    from aerovis.detectors.profile import shipped_profiles

    rows = []
    for name, path in shipped_profiles().items():
        profile = load_profile(name, path.parent)
        state = _file_state(profile)
        rows.append({"name": name, "format": profile.format, "decoder": profile.decoder,
                     "input_size": list(profile.input_size), "resize": profile.resize,
                     "classes": len(profile.classes), "model": profile.model,
                     "config": profile.config, "found": state["found"], "path": state["path"],
                     "config_path": state["config_path"],
                     "how": state["how"], "description": profile.description,
                     "source": profile.source,
                     "fetch": profile.download.name if profile.download else None})
    return rows


@app.callback()
def models(
    ctx: typer.Context,
    as_json: bool = typer.Option(False, "--json", help="Print the list as JSON."),
) -> None:
    """List the shipped model profiles for dnn_detect, and whether their files are found."""
    if ctx.invoked_subcommand is not None:
        return
    rows = profile_rows()
    if as_json:
        print(json.dumps(rows, indent=2))
        return
    for row in rows:
        print(f"{row['name']}: {row['description']}")
        print(f"  {row['format']}, {row['input_size'][0]}x{row['input_size'][1]} "
              f"({row['resize']}), {row['classes']} classes, decoder {row['decoder']}")
        if row["found"]:
            print(f"  found: {row['path']}"
                  + (f" and {row['config_path']}" if row["config_path"] else ""))
        else:
            files = row["model"] + (f", {row['config']}" if row["config"] else "")
            print(f"  not found ({files}): {row['how']}")
        if row["source"]:
            print(f"  source: {row['source']}")
    print(f"search path: {describe_search_path()}")


@app.command("fetch")
def fetch(
    name: str = typer.Argument(..., help="A model name (yolox-nano), its profile, or a "
                               "profile YAML with a download section."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar or summary."),
) -> None:
    """Download a model into the user cache, kept only if its sha256 matches the pin.

    AEROVIS_MODELS_URL=http://host/folder fetches the same file name from a mirror.
    """
    messages = Messages(quiet=quiet)
    profile = store_ops.profile_for(name, "fetch")
    url = store_ops.download_url(profile)
    if messages.wants_progress():
        bar = Progress(BarColumn(), DownloadColumn(), TransferSpeedColumn(),
                       console=messages.console, transient=True)
        with bar:
            task = bar.add_task("download", total=None)
            done = store_ops.fetch(profile, lambda n, total: bar.update(task, completed=n,
                                                                       total=total))
    else:
        done = store_ops.fetch(profile)
    messages.info(f"{profile.name}: downloaded {url}, verified sha256, saved {done.path}")


@app.command("install")
def install(
    name: str = typer.Argument(..., help="A model name (yolox-nano) or profile."),
    file: Path = typer.Argument(..., help="The model file you have."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No warning or summary."),
) -> None:
    """Copy a model file you already have into the user cache, after checking that it loads
    and gives the outputs the profile reads."""
    messages = Messages(quiet=quiet)
    profile = store_ops.profile_for(name, "install")
    done = store_ops.install(profile, file)
    if done.warning:
        messages.warn(done.warning)
    messages.info(f"{profile.name}: installed {done.path}")
    sys.stdout.flush()
