"""`shelfpick demo`: the README's main job on a built-in default."""

from __future__ import annotations

from pathlib import Path

import click

from shelfpick.bench.stats import markdown_table
from shelfpick.cli.common import config_option, get_config, reports_errors
from shelfpick.datasets.generator import generate_scene
from shelfpick.planning.algorithms.registry import ALGORITHMS
from shelfpick.planning.model import GraspModel
from shelfpick.planning.runner import plan_scene, reference_optimum
from shelfpick.scene_io import save_scene


@click.command("demo")
@click.option("--n", "n", type=click.IntRange(min=2), default=10, show_default=True)
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--out", type=click.Path(file_okay=False), default="out/demo", show_default=True)
@config_option
@reports_errors
def demo(n: int, seed: int, out: str, config_path: str | None) -> None:
    """Generate a scene, plan it with every algorithm, print the table and draw the optimal plan."""
    from shelfpick.viz.scene_plot import draw_scene

    config = get_config(config_path)
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    scene = generate_scene(n, seed, config)
    save_scene(scene, out_dir / "scene.json")
    model = GraspModel(scene, config)
    ref = reference_optimum(model, config)
    results = {a: plan_scene(scene, a, config, reference=ref) for a in ALGORITHMS}
    rows = [[a, r.status, str(r.removed) if r.valid else "–", {True: "yes", False: "no", None: "–"}[r.optimal],
             " → ".join(r.sequence) if r.valid else (r.reason or ""), f"{r.planning_time_s * 1e3:.2f} ms"]
            for a, r in results.items()]
    click.echo(f"scene: {n} objects, seed {seed}, target {scene.target!r}, "
               f"lower bound H_G = {results['optimal'].lower_bound}\n")
    click.echo(markdown_table(["algorithm", "status", "K", "optimal", "removal order", "time"], rows))
    picture = draw_scene(model, out_dir / "scene.png", results["optimal"], title=f"demo: N={n}, seed {seed}")
    click.echo(f"\nwrote {out_dir / 'scene.json'} and {picture}")
