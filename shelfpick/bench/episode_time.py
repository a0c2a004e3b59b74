"""`shelfpick bench retrieve`: closed-loop episodes timed one at a time against a wall-time
target (issue 5: one N = 8 episode with `sim-camera` perception within 90 s on this machine).

One at a time, each in a fresh process: two episodes side by side on two cores share them
with PyBullet's and OMPL's threads, and the target is about one episode. Each scene is what
`shelfpick scene generate --n N --seed S` writes, and the episode is what `shelfpick retrieve`
runs on it with its default seed, so a row can be re-run by hand.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from shelfpick.bench.plots import write_results
from shelfpick.bench.stats import fmt, markdown_table, quantile
from shelfpick.config import Config
from shelfpick.eval.executors import run_in_order


def _episode(job: tuple) -> dict:
    n, scene_seed, algo, perception, config = job
    from shelfpick.datasets.generator import generate_scene
    from shelfpick.execution.episode import run_episode

    r = run_episode(generate_scene(n, scene_seed, config), algo, config, perception=perception, seed=0)
    return {
        "n": n,
        "scene_seed": scene_seed,
        "algorithm": algo,
        "perception": perception,
        "success": r.success,
        "cause": r.cause,
        "K": r.k,
        "perception_time_s": r.perception_time_s,
        "motion_time_s": r.motion_time_s,
        "wall_time_s": r.wall_time_s,
    }


@dataclass
class EpisodeTimes:
    rows: list[dict]
    summary: list[dict]
    settings: dict


def run(
    n: int, seeds: list[int], algo: str, perception: str, target_s: float, config: Config, progress: bool = True
) -> EpisodeTimes:
    jobs = [(n, s, algo, perception, config) for s in seeds]
    # one episode at a time, each in a fresh process (run_in_order), so no episode's wall time
    # includes another's
    with tqdm(total=len(jobs), desc="bench retrieve", unit="episode", disable=not progress) as bar:
        rows = run_in_order(_episode, jobs, 1, bar.update)
    for row in rows:
        row["within_target"] = row["wall_time_s"] <= target_s
    walls = [r["wall_time_s"] for r in rows]
    summary = [
        {
            "algorithm": algo,
            "perception": perception,
            "n": n,
            "episodes": len(rows),
            "successes": sum(r["success"] for r in rows),
            "within_target": sum(r["within_target"] for r in rows),
            "target_s": target_s,
            "wall_median_s": quantile(walls, 0.5),
            "wall_max_s": max(walls),
        }
    ]
    settings = {"n": n, "seeds": seeds, "algorithm": algo, "perception": perception, "wall_target_s": target_s}
    return EpisodeTimes(rows, summary, settings)


def table(b: EpisodeTimes) -> str:
    s = b.summary[0]
    header = ["scene seed", "outcome", "K", "perception", "motion planning", "wall", f"≤ {s['target_s']:g} s"]
    rows = [
        [
            str(r["scene_seed"]),
            "success" if r["success"] else f"failed: {r['cause']}",
            str(r["K"]),
            fmt(r["perception_time_s"], 2, 1, " s"),
            fmt(r["motion_time_s"], 1, 1, " s"),
            fmt(r["wall_time_s"], 1, 1, " s"),
            "yes" if r["within_target"] else "no",
        ]
        for r in b.rows
    ]
    return (
        markdown_table(header, rows)
        + f"\n\n{s['algorithm']} with {s['perception']} perception at N = {s['n']}, one episode at a time: "
        f"{s['within_target']} of {s['episodes']} within {s['target_s']:g} s, {s['successes']} succeeded; "
        f"wall median {fmt(s['wall_median_s'], 1, 1, ' s')}, max {fmt(s['wall_max_s'], 1, 1, ' s')}."
    )


def _plot(b: EpisodeTimes, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    labels = [str(r["scene_seed"]) for r in b.rows]
    colours = ["tab:green" if r["success"] else "tab:red" for r in b.rows]
    ax.bar(labels, [r["wall_time_s"] for r in b.rows], color=colours)
    ax.axhline(b.settings["wall_target_s"], color="k", linestyle="--", label="target")
    ax.set_xlabel("scene seed (green: success, red: failure)")
    ax.set_ylabel("episode wall time [s]")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write(b: EpisodeTimes, out: Path) -> list[Path]:
    paths = write_results(out, b.settings, b.summary, b.rows, table(b))
    paths.append(out / "wall_per_episode.png")
    _plot(b, paths[-1])
    return paths
