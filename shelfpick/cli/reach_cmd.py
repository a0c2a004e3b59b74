"""`shelfpick reach-map`: sample where the simulated arm can hold a horizontal grasp at all."""

from __future__ import annotations

import click

from shelfpick.cli.common import config_option, force_option, get_config, reports_errors


@click.command("reach-map")
@click.option("--out", type=click.Path(dir_okay=False), required=True, help="Map file to write (.npz).")
@force_option
@config_option
@reports_errors
def reach_map(out, force, config_path) -> None:
    """Sample the arm's reach over the grid of `sim.reach_map` (configs/sim.yaml) and write the
    map planning asks before motion planning (docs/design.md). Point `sim.reach_map.file` at
    the file to use it instead of the one the package ships; minutes on one core."""
    import numpy as np
    from tqdm import tqdm

    from shelfpick.execution.reach_map import build_reach_map
    from shelfpick.outputs import check_output, staged

    check_output(out, inputs=[config_path], force=force, kinds="reach map")
    config = get_config(config_path)
    g = config.sim.reach_map
    rays = len(np.arange(g.bearings_deg[0], g.bearings_deg[1] + 1e-9, g.bearings_deg[2]))
    rays *= len(np.arange(-config.model.sector_deg, config.model.sector_deg + 1e-9, g.offset_step_deg))
    rays *= len(g.heights)
    with tqdm(total=rays, desc="reach map", unit="ray") as bar:
        built = build_reach_map(config, progress=bar.update)
    with staged(out) as tmp:
        built.save(tmp)
    reached = np.isfinite(built.far)
    click.echo(
        f"wrote {out}: {reached.sum()} of {reached.size} rays reach; distance from the base "
        f"{np.nanmin(built.near):.2f}-{np.nanmax(built.far):.2f} m"
    )
