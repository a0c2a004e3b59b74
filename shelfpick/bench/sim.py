"""`shelfpick bench sim`: whole retrievals in physics on generated scenes (the paper's Table 3,
Fig. 10b). Episodes run in a process pool, one PyBullet world each; every episode's seed is
derived from (run seed, N, instance), so results do not depend on the number of workers.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from shelfpick.bench.planners import scene_seed
from shelfpick.bench.plots import plot_vs_n, write_results
from shelfpick.bench.results_page import NOT_FOUND, NOT_FOUND_NOTE, PAPER_ALGORITHMS
from shelfpick.bench.stats import (
    cause_lines,
    failure_causes,
    fmt,
    markdown_table,
    mean_std,
    quantile,
    success_where_reachable,
)
from shelfpick.config import Config


def _episode(args) -> dict:
    n, instance, seed, algo, config = args
    from shelfpick.datasets.generator import generate_scene
    from shelfpick.execution.episode import run_episode
    from shelfpick.execution.feasibility import target_alone_refusal

    scene = generate_scene(n, seed, config)
    r = run_episode(scene, algo, config, seed=seed)
    # after the episode, so that it does not draw from the episode's generators
    unreachable = None if r.success else target_alone_refusal(scene, config, seed)
    grasps = [s.motion_time_s for s in r.steps]
    grasp_plans = [s.grasp_planning_s for s in r.steps if s.grasp_planning_s > 0]
    return {
        "n": n,
        "instance": instance,
        "scene_seed": seed,
        "algorithm": algo,
        "success": r.success,
        "cause": r.cause,
        "removed": r.k,
        "planning_time_s": r.planning_time_s,
        "motion_time_s": r.motion_time_s,
        "motion_per_grasp_s": float(np.mean(grasps)) if grasps else None,
        "grasp_planning_s": grasp_plans,
        "sim_time_s": r.sim_time_s,
        "wall_time_s": r.wall_time_s,
        "arm_solvable": unreachable is None,
        # removals chosen with the hook, and how many of them the arm then carried out
        "steps_tried": len(r.steps),
        "steps_ok": sum(s.outcome in ("removed", "retrieved") for s in r.steps),
    }


@dataclass
class SimBench:
    rows: list[dict]
    summary: list[dict]
    settings: dict


def run(
    ns: list[int],
    instances: int,
    seed: int,
    algorithms: Sequence[str],
    config: Config,
    workers: int,
    progress: bool = True,
) -> SimBench:
    jobs = [(n, i, scene_seed(seed, n, i), a, config) for n in ns for i in range(instances) for a in algorithms]
    rows = []
    # one process per episode: nothing an episode leaves in PyBullet or OMPL (both process-wide)
    # can reach the next; the episode's randomness comes from its own seed either way
    with ProcessPoolExecutor(max_workers=workers, max_tasks_per_child=1) as pool:
        for row in tqdm(
            pool.map(_episode, jobs), total=len(jobs), desc="bench sim", unit="episode", disable=not progress
        ):
            rows.append(row)
    summary = []
    for a in algorithms:
        for n in ns:
            sel = [r for r in rows if r["algorithm"] == a and r["n"] == n]
            ok = [r for r in sel if r["success"]]
            k_mean, k_std = mean_std([r["removed"] for r in ok])
            causes = failure_causes(sel)
            solvable, rate_solvable = success_where_reachable(sel, lambda r: r["arm_solvable"])
            tried = sum(r.get("steps_tried", 0) for r in sel)
            summary.append(
                {
                    "algorithm": a,
                    "n": n,
                    "episodes": len(sel),
                    "success_rate": len(ok) / len(sel) if sel else None,
                    "arm_solvable": solvable,
                    "success_rate_solvable": rate_solvable,
                    "arm_agrees": sum(r.get("steps_ok", 0) for r in sel) / tried if tried else None,
                    "k_mean": k_mean,
                    "k_std": k_std,
                    "planning_median_s": quantile([r["planning_time_s"] for r in sel], 0.5),
                    "motion_per_grasp_median_s": quantile(
                        [r["motion_per_grasp_s"] for r in sel if r["motion_per_grasp_s"] is not None], 0.5
                    ),
                    "grasp_planning_median_s": quantile([t for r in sel for t in r["grasp_planning_s"]], 0.5),
                    "wall_median_s": quantile([r["wall_time_s"] for r in sel], 0.5),
                    "wall_max_s": max((r["wall_time_s"] for r in sel), default=None),
                    "failure_causes": causes,
                }
            )
    settings = {"n": ns, "instances": instances, "seed": seed, "algorithms": algorithms, "workers": workers}
    return SimBench(rows, summary, settings)


def k_comparison(rows: list[dict], better: str = "global", than: str = "local") -> tuple[int, int] | None:
    """(scenes both algorithms solved, of those where `better` removed no more than `than`),
    the paper's claim that GlobalSearch never removes more than LocalSearch; None unless both ran."""
    solved: dict[str, dict[tuple[int, int], int]] = {better: {}, than: {}}
    for r in rows:
        if r["algorithm"] in solved and r["success"]:
            solved[r["algorithm"]][(r["n"], r["instance"])] = r["removed"]
    if not {r["algorithm"] for r in rows} >= {better, than}:
        return None
    both = solved[better].keys() & solved[than].keys()
    return len(both), sum(solved[better][k] <= solved[than][k] for k in both)


def table(b: SimBench) -> str:
    header = [
        "algorithm",
        "N",
        "success",
        "success where the arm can reach the target",
        "infeasible (arm)",
        "model and arm agree",
        "K mean (std)",
        "K (paper, Figs. 10a / 11a)",
        "planning (median)",
        "grasp motion plan (median)",
        "all motion per removal (median)",
        "episode wall (median / max)",
    ]
    rows = [
        [
            s["algorithm"],
            str(s["n"]),
            fmt(s["success_rate"], 0, 100, "%"),
            f"{fmt(s['success_rate_solvable'], 0, 100, '%')} of {s['arm_solvable']}",
            str(s["episodes"] - s["arm_solvable"]),
            fmt(s.get("arm_agrees"), 0, 100, "%"),
            f"{fmt(s['k_mean'])} ({fmt(s['k_std'])})",
            # the paper's K values of Figs. 10a / 11a are not in the text the project has
            NOT_FOUND if s["algorithm"] in PAPER_ALGORITHMS else "–",
            fmt(s["planning_median_s"], 1, 1e3, " ms"),
            fmt(s["grasp_planning_median_s"], 2, 1, " s"),
            fmt(s["motion_per_grasp_median_s"], 2, 1, " s"),
            f"{fmt(s['wall_median_s'], 1, 1, ' s')} / {fmt(s['wall_max_s'], 1, 1, ' s')}",
        ]
        for s in b.summary
    ]
    text = markdown_table(header, rows)
    notes = [
        "infeasible (arm): scenes whose target the arm cannot take even from an otherwise empty shelf "
        "(`plan --motion` reports them infeasible); model and arm agree: of the removals chosen with the "
        f"feasibility hook, the share the arm carried out. {NOT_FOUND_NOTE}"
    ]
    compared = k_comparison(b.rows)
    if compared is not None:
        notes.append(f"global removed no more than local in {compared[1]} of the {compared[0]} scenes both solved.")
    return text + "\n\n" + "\n".join(notes) + cause_lines(b.summary)


def write(b: SimBench, out: Path) -> list[Path]:
    paths = write_results(out, b.settings, b.summary, b.rows, table(b))
    paths += [out / "success_vs_n.png", out / "time_vs_n.png"]
    algos = b.settings["algorithms"]
    plot_vs_n(b.summary, algos, "success_rate", "success rate [%]", paths[3], scale=100)
    plot_vs_n(b.summary, algos, "wall_median_s", "median episode wall time [s]", paths[4])
    return paths
