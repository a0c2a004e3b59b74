"""`shelfpick report DIR`: one Markdown report of a benchmark or evaluation folder."""

from __future__ import annotations

from pathlib import Path

import click

from shelfpick.cli.common import reports_errors


@click.command("report")
@click.argument("folder", type=click.Path())
@reports_errors
def report(folder) -> None:
    """Write DIR/report.md: settings, the results table and every plot in the folder."""
    from shelfpick.bench.report import write_report

    click.echo(f"wrote {write_report(Path(folder))}")
