"""The command line (typer)."""

from stagedecouple.cli.app import main

__all__ = ["main"]
