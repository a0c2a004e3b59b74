"""`shelfpick cell init|show`: describe your own shelf, and check it and the camera calibration
against a recording (docs/cell.md)."""

from __future__ import annotations

import json

import click

from shelfpick.cli.common import config_option, extrinsics_option, force_option, get_config, reports_errors


@click.group("cell")
def cell() -> None:
    """Your shelf, robot base and drop-off in one file (docs/cell.md)."""


@cell.command("init")
@click.option("--out", type=click.Path(dir_okay=False), required=True, help="Cell file to write (.yaml).")
@force_option
@reports_errors
def init(out, force) -> None:
    """Write the built-in cell (the simulated shelf, commented) as a starting point to measure yours into."""
    from importlib import resources

    from shelfpick.outputs import atomic_write_text, check_output

    check_output(out, force=force, kinds="cell")
    atomic_write_text(out, resources.files("shelfpick.configs").joinpath("cell.yaml").read_text())
    click.echo(f"wrote {out}")


@cell.command("show")
@click.argument("cell_path", type=click.Path(dir_okay=False))
@click.option("--bag", "bag_path", type=click.Path(), required=True, help="A recording of the shelf.")
@click.option(
    "--out",
    type=click.Path(dir_okay=False),
    default=None,
    help="Picture to write (.png; .pdf or .svg also work): the cloud over the declared shelf, from the top, "
    "the front and the side.",
)
@click.option("--json", "as_json", is_flag=True, help="Print the figures as one JSON object.")
@extrinsics_option
@force_option
@config_option
@reports_errors
def show(cell_path, bag_path, out, as_json, extrinsics_path, force, config_path) -> None:
    """Draw the first frame of each camera in BAG over the shelf CELL_PATH declares, and print the
    share of its points inside the shelf and how far from their declared places the board's top
    and the walls' faces were seen (0 mm when camera and cell agree)."""
    from shelfpick.cell_check import check_cameras
    from shelfpick.cli.perceive_cmd import read_recording
    from shelfpick.outputs import check_output, staged

    if out is not None:
        check_output(out, inputs=[cell_path, bag_path, config_path, extrinsics_path], force=force, kinds="figure")
    config = get_config(config_path, cell_path)
    checks = check_cameras(read_recording(bag_path, config, extrinsics_path), config)
    if out is not None:
        from shelfpick.viz.cell_plot import draw_cell_check

        with staged(out) as tmp:
            draw_cell_check(
                checks, config.cell, tmp, config.perception.calibration.max_points, f"{bag_path} over {cell_path}"
            )
    points = sum(len(c.points) for c in checks)
    inside = sum(int(c.inside.sum()) for c in checks)
    summary = {
        "cell": cell_path,
        "bag": bag_path,
        "inside_share": inside / points if points else 0.0,
        "cameras": [
            {
                "camera": c.camera,
                "points": len(c.points),
                "inside_share": c.inside_share,
                "surfaces": [s.to_json() for s in c.surfaces],
            }
            for c in checks
        ],
        "out": out,
    }
    if as_json:
        click.echo(json.dumps(summary))
        return
    for c in checks:
        click.echo(f"{c.camera}: {c.inside_share:.1%} of {len(c.points)} points inside the declared shelf")
        for s in c.surfaces:
            where = f"{'xyz'[s.axis]} = {s.declared:g} m"
            if s.offset is not None:
                seen = f"seen {s.offset * 1000:+.1f} mm off ({s.points} points)"
            else:
                band = config.perception.calibration.surface_band
                seen = f"no flat face within {band * 1000:g} mm" + (f" ({s.points} points)" if s.points else "")
            click.echo(f"  {s.name} ({where}): {seen}")
    click.echo(f"{bag_path}: {summary['inside_share']:.1%} of the points inside the shelf {cell_path} declares")
    if out is not None:
        click.echo(f"wrote {out}", err=True)
