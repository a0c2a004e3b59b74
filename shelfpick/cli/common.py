"""What every subcommand shares: loading config and scenes, and turning errors into exit codes."""

from __future__ import annotations

import functools
import sys

import click

from shelfpick.config import Config, load_config
from shelfpick.errors import EXIT_BAD_INPUT, GenerationError, InputError
from shelfpick.scene import Scene
from shelfpick.scene_io import load_scene

config_option = click.option("--config", "config_path", type=click.Path(dir_okay=False),
                             help="YAML file overriding sections of configs/ (gripper, model, planner, generator, bench).")


def fail(message: str, code: int = EXIT_BAD_INPUT) -> None:
    click.echo(f"shelfpick: error: {message}", err=True)
    sys.exit(code)


def reports_errors(func):
    """Map user-facing errors to a one-line message and exit status 2 instead of a traceback."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            return func(*args, **kwargs)
        except InputError as exc:
            fail(str(exc))
        except GenerationError as exc:
            fail(str(exc))

    return wrapper


def get_config(path: str | None) -> Config:
    return load_config(path)


def read_scene(path: str, config: Config) -> Scene:
    return load_scene(path, eps=config.model.geometry_eps)
