"""`shelfpick bench twin`: `run BAG --execute` on the scenes `bench perception` records.

Each scene is the one `bench perception` draws for (seed, N, instance), recorded with the same
cameras (`bench.perception.cameras`: both tripods), written to a bag and read back; perception
fuses its views and is scored against the truth as `bench perception` scores it; then the scene's
digital twin is compared with the recording and the target is retrieved there
(`execution.twin_episode`). A scene's perception is *right* when every object the cameras see
(`bench.perception.min_visible`) was found, no detection matches nothing, and the target was
identified: there a twin that succeeds says the robot would act on the real shelf as it did here.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from shelfpick.bench.planners import scene_seed
from shelfpick.bench.plots import write_results
from shelfpick.bench.stats import failure_causes, fmt, markdown_table, mean_std, quantile
from shelfpick.config import Config
from shelfpick.eval.executors import process_pool
from shelfpick.eval.sweep import wilson


def _scene(args) -> dict:
    n, instance, seed, algo, config = args
    from shelfpick.bench.perception import record_and_read, score_views
    from shelfpick.datasets.generator import generate_scene
    from shelfpick.execution.twin_episode import run_twin

    wall0 = time.perf_counter()
    truth = generate_scene(n, seed, config)
    shot, frames = record_and_read(truth, seed, config)
    t0 = time.perf_counter()
    scored, seen = score_views(n, instance, seed, config, truth, shot, frames)
    perception_s = time.perf_counter() - t0
    right = bool(
        seen is not None
        and scored["found"] == scored["visible_objects"]
        and scored["unmatched"] == 0
        and scored["target_identified"]
    )
    row = {
        "n": n,
        "instance": instance,
        "scene_seed": seed,
        "algorithm": algo,
        "objects_seen": len(seen.scene) if seen is not None else 0,
        "visible_objects": scored["visible_objects"],
        "found": scored["found"],
        "unmatched": scored["unmatched"],
        "target_identified": scored["target_identified"],
        "perception_right": right,
        "plan_valid_on_truth": scored["plan_valid"],
        "perception_s": perception_s,
    }
    if seen is None:
        row.update(
            {
                "success": False,
                "cause": f"perception: {scored['error']}",
                "removed": None,
                "depth_diff_mm": None,
                "objects_depth_diff_mm": None,
                "depth_off_share": None,
                "episode_wall_s": None,
                "motion_time_s": None,
                "twin_perception_s": None,
            }
        )
    else:
        twin, _ = run_twin(seen.scene, frames, algo, config, seed=seed)
        r = twin.episode
        assert r is not None
        row.update(
            {
                "success": r.success,
                "cause": r.cause,
                "removed": r.k,
                "depth_diff_mm": twin.median_mm,
                "objects_depth_diff_mm": twin.objects_median_mm,
                "depth_off_share": twin.off_share,
                "episode_wall_s": r.wall_time_s,
                "motion_time_s": r.motion_time_s,
                "twin_perception_s": r.perception_time_s,
            }
        )
    row["wall_s"] = time.perf_counter() - wall0
    return row


@dataclass
class TwinBench:
    rows: list[dict]
    summary: list[dict]
    settings: dict


def summarise(sel: list[dict], z: float) -> dict:
    """One N's rows: success overall and where perception was right, K, the depth figures, times."""
    ok = [r for r in sel if r["success"]]
    right = [r for r in sel if r["perception_right"]]
    lo, hi = wilson(len(ok), len(sel), z)
    right_ok = [r for r in right if r["success"]]
    rlo, rhi = wilson(len(right_ok), len(right), z)
    k_mean, k_std = mean_std([r["removed"] for r in ok])
    depth = [r["depth_diff_mm"] for r in sel if r["depth_diff_mm"] is not None]
    depth_right = [r["depth_diff_mm"] for r in right if r["depth_diff_mm"] is not None]
    obj_right = [r["objects_depth_diff_mm"] for r in right if r["objects_depth_diff_mm"] is not None]

    def off(rows: list[dict]) -> float | None:
        return quantile([r["depth_off_share"] for r in rows if r.get("depth_off_share") is not None], 0.5)

    wrong = [r for r in sel if not r["perception_right"]]
    valid = [r for r in sel if r.get("plan_valid_on_truth")]
    walls = [r["wall_s"] for r in sel]
    return {
        "scenes": len(sel),
        "success_rate": len(ok) / len(sel) if sel else None,
        "ci_low": lo,
        "ci_high": hi,
        "perception_right": len(right),
        "success_rate_right": len(right_ok) / len(right) if right else None,
        "ci_low_right": rlo,
        "ci_high_right": rhi,
        "k_mean": k_mean,
        "k_std": k_std,
        "depth_diff_median_mm": quantile(depth, 0.5),
        "depth_diff_max_mm": max(depth) if depth else None,
        "depth_diff_median_right_mm": quantile(depth_right, 0.5),
        "depth_diff_max_right_mm": max(depth_right) if depth_right else None,
        "objects_depth_diff_median_right_mm": quantile(obj_right, 0.5),
        "off_share_median_right": off(right),
        "off_share_median_wrong": off(wrong),
        "plan_valid_on_truth": len(valid),
        "success_rate_valid": sum(bool(r["success"]) for r in valid) / len(valid) if valid else None,
        "wall_median_s": quantile(walls, 0.5),
        "wall_p95_s": quantile(walls, 0.95),
        "failure_causes": failure_causes(sel),
    }


def run(
    ns: list[int], instances: int, seed: int, algo: str, config: Config, workers: int, progress: bool = True
) -> TwinBench:
    jobs = [(n, i, scene_seed(seed, n, i), algo, config) for n in ns for i in range(instances)]
    t0 = time.perf_counter()
    with process_pool(workers) as pool:
        rows = list(
            tqdm(pool.map(_scene, jobs), total=len(jobs), desc="bench twin", unit="scene", disable=not progress)
        )
    z = config.bench.eval.z
    summary = [dict(summarise([r for r in rows if r["n"] == n], z), n=n, algorithm=algo) for n in ns]
    settings = {
        "n": ns,
        "instances": instances,
        "seed": seed,
        "algorithm": algo,
        "workers": workers,
        "cameras": config.bench.perception.cameras,
        "detector": config.perception.detector,
        "confidence": config.bench.eval.confidence,
        "wall_s": time.perf_counter() - t0,
    }
    return TwinBench(rows, summary, settings)


def table(b: TwinBench) -> str:
    header = [
        "algorithm",
        "N",
        "retrieved in the twin",
        "perception right",
        "retrieved where right",
        "K mean (std)",
        "depth diff median (max)",
        "where right: median (max)",
        "where right, objects only",
        "pixels off: right / wrong",
        "plan valid on truth: scenes, retrieved",
        "wall per scene median / p95",
    ]
    rows = [
        [
            s["algorithm"],
            str(s["n"]),
            f"{fmt(s['success_rate'], 0, 100, '%')} [{fmt(s['ci_low'], 0, 100)}–{fmt(s['ci_high'], 0, 100)}]",
            f"{s['perception_right']} of {s['scenes']}",
            f"{fmt(s['success_rate_right'], 0, 100, '%')} [{fmt(s['ci_low_right'], 0, 100)}–"
            f"{fmt(s['ci_high_right'], 0, 100)}]",
            f"{fmt(s['k_mean'], 2)} ({fmt(s['k_std'], 2)})",
            f"{fmt(s['depth_diff_median_mm'], 1, 1, ' mm')} ({fmt(s['depth_diff_max_mm'], 1, 1, ' mm')})",
            f"{fmt(s['depth_diff_median_right_mm'], 1, 1, ' mm')} ({fmt(s['depth_diff_max_right_mm'], 1, 1, ' mm')})",
            fmt(s["objects_depth_diff_median_right_mm"], 1, 1, " mm"),
            f"{fmt(s.get('off_share_median_right'), 2, 100, ' %')} / {fmt(s.get('off_share_median_wrong'), 2, 100, ' %')}",
            f"{s.get('plan_valid_on_truth', '–')}, {fmt(s.get('success_rate_valid'), 0, 100, '%')}",
            f"{fmt(s['wall_median_s'], 0, 1, ' s')} / {fmt(s['wall_p95_s'], 0, 1, ' s')}",
        ]
        for s in b.summary
    ]
    text = markdown_table(header, rows)
    text += (
        f"\n\nSuccess with its {b.settings['confidence'] * 100:.0f} % Wilson interval; depth differences are each "
        "scene's median absolute difference between the recorded and the twin's depth over the shelf, "
        "summarised over scenes; pixels off: the median over scenes of the share of compared pixels "
        "differing by more than sim.twin.off_mm, where perception was right / not. Perception is right "
        "when every object the cameras see was found, no detection matches nothing and the target was "
        "identified; plan valid on truth: the plan on the perceived scene is valid on the true one."
    )
    causes = [
        f"- N={s['n']}: " + ", ".join(f"{k} ({v})" for k, v in s["failure_causes"].items())
        for s in b.summary
        if s["failure_causes"]
    ]
    if causes:
        text += "\n\nFailure causes:\n" + "\n".join(causes)
    return text


def write(b: TwinBench, out: Path) -> list[Path]:
    paths = write_results(out, b.settings, b.summary, b.rows, table(b))
    picture = out / "twin_scenes.png"
    plot_scenes(b.rows, picture)
    return [*paths, picture]


def plot_scenes(rows: list[dict], path: Path) -> None:
    """Each scene's share of pixels the twin sees more than `sim.twin.off_mm` away from the
    recording, retrieved or not, where perception was right or not: a failure with a high share
    is a twin unlike the shelf (perception's doing), one with a low share the plan's or the arm's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.5))
    for right, colour in ((True, "tab:blue"), (False, "tab:orange")):
        for ok, marker in ((True, "o"), (False, "x")):
            pts = [
                (i, 100 * r["depth_off_share"])
                for i, r in enumerate(rows)
                if bool(r.get("perception_right")) == right
                and bool(r.get("success")) == ok
                and r.get("depth_off_share") is not None
            ]
            if pts:
                label = f"{'retrieved' if ok else 'failed'}, perception {'right' if right else 'wrong'}"
                xs, ys = zip(*pts)
                ax.scatter(xs, ys, c=colour, marker=marker, s=40 if ok else 70, label=label)
    ax.set_xlabel("scene")
    ax.set_ylabel("pixels off [%]")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
