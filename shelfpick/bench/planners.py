"""`shelfpick bench planners`: every planner on the same generated scenes (the paper's Table 2,
Figs. 10a and 11).

Each scene's exact optimum is computed once, outside the timed runs, to mark which plans
are optimal. Times include building the scene's graspability model, since every planner
pays for it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from shelfpick.bench.plots import plot_vs_n, write_results
from shelfpick.bench.stats import fmt, markdown_table, mean_std, quantile
from shelfpick.config import Config
from shelfpick.datasets.generator import generate_scene, generator_workspace
from shelfpick.planning.model import GraspModel
from shelfpick.planning.policies import check_algorithm, plan_with
from shelfpick.planning.runner import reference_optimum


def scene_seed(seed: int, n: int, instance: int) -> int:
    """Independent, reproducible seed per (run seed, N, instance)."""
    return int(np.random.SeedSequence([seed, n, instance]).generate_state(1)[0])


@dataclass
class PlannerBench:
    rows: list[dict]
    summary: list[dict]
    settings: dict


def run(
    ns: list[int],
    instances: int,
    seed: int,
    algorithms: list[str],
    config: Config,
    width: float | None = None,
    progress: bool = True,
) -> PlannerBench:
    for a in algorithms:
        check_algorithm(a)
    rows = []
    bar = tqdm(total=len(ns) * instances, desc="bench planners", unit="scene", disable=not progress)
    for n in ns:
        for i in range(instances):
            s = scene_seed(seed, n, i)
            scene = generate_scene(n, s, config, width=width)
            ref = reference_optimum(GraspModel(scene, config), config)
            k_star = None if ref.sequence is None else len(ref.sequence) - 1
            for algo in algorithms:
                r = plan_with(algo, scene, config, reference=ref)
                rows.append(
                    {
                        "n": n,
                        "instance": i,
                        "scene_seed": s,
                        "algorithm": algo,
                        "status": r.status,
                        "valid": r.valid,
                        "removed": r.removed if r.valid else None,
                        "k_star": k_star,
                        "optimal": r.optimal,
                        "lower_bound": r.lower_bound,
                        "planning_time_s": r.planning_time_s,
                        "nodes": r.nodes,
                        "decisions": len(r.decision_times_s),
                        "max_decision_time_s": max(r.decision_times_s) if r.decision_times_s else None,
                        "mean_decision_time_s": float(np.mean(r.decision_times_s)) if r.decision_times_s else None,
                        "reason": r.reason,
                    }
                )
            bar.update(1)
    bar.close()
    settings = {
        "n": ns,
        "instances": instances,
        "seed": seed,
        "algorithms": algorithms,
        "width": width if width is not None else generator_workspace(config).width,
        "depth": generator_workspace(config).depth,
        "config": config.model_dump(by_alias=True),
    }
    return PlannerBench(rows, summarise(rows, algorithms, ns, config.bench.time_quantile), settings)


def summarise(rows: list[dict], algorithms: list[str], ns: list[int], q: float) -> list[dict]:
    out = []
    for algo in algorithms:
        for n in ns:
            sel = [r for r in rows if r["algorithm"] == algo and r["n"] == n]
            ok = [r for r in sel if r["valid"]]
            times = [r["planning_time_s"] for r in sel]
            decisions = [r["mean_decision_time_s"] for r in sel if r["mean_decision_time_s"] is not None]
            k_mean, k_std = mean_std([r["removed"] for r in ok])
            out.append(
                {
                    "algorithm": algo,
                    "n": n,
                    "instances": len(sel),
                    "success_rate": len(ok) / len(sel) if sel else None,
                    "optimal_rate": sum(1 for r in sel if r["optimal"]) / len(sel) if sel else None,
                    "k_mean": k_mean,
                    "k_std": k_std,
                    # mean K - K* over successes: K alone flatters a planner that fails the hard scenes
                    "excess_k_mean": float(np.mean([r["removed"] - r["k_star"] for r in ok])) if ok else None,
                    "time_median_s": quantile(times, 0.5),
                    f"time_p{round(q * 100)}_s": quantile(times, q),
                    "nodes_mean": float(np.mean([r["nodes"] for r in sel])) if sel else None,
                    "decision_median_s": quantile(decisions, 0.5),
                }
            )
    return out


def table(bench: PlannerBench) -> str:
    qkey = next(k for k in bench.summary[0] if k.startswith("time_p"))
    header = [
        "algorithm",
        "N",
        "success",
        "K = K*",
        "K mean (std)",
        "K − K*",
        "median time",
        qkey[5:8] + " time",
        "nodes",
        "per decision",
    ]
    rows = [
        [
            s["algorithm"],
            str(s["n"]),
            fmt(s["success_rate"], 0, 100, "%"),
            fmt(s["optimal_rate"], 0, 100, "%"),
            f"{fmt(s['k_mean'])} ({fmt(s['k_std'])})",
            fmt(s["excess_k_mean"]),
            fmt(s["time_median_s"], 2, 1e3, " ms"),
            fmt(s[qkey], 2, 1e3, " ms"),
            fmt(s["nodes_mean"], 1),
            fmt(s["decision_median_s"], 3, 1e3, " ms"),
        ]
        for s in bench.summary
    ]
    return markdown_table(header, rows)


def write(bench: PlannerBench, out: Path) -> list[Path]:
    paths = write_results(out, bench.settings, bench.summary, bench.rows, table(bench))
    paths += [out / "k_vs_n.png", out / "time_vs_n.png", out / "success_vs_n.png"]
    algos = bench.settings["algorithms"]
    plot_vs_n(bench.summary, algos, "k_mean", "mean removals K (successful runs)", paths[3])
    plot_vs_n(bench.summary, algos, "time_median_s", "median planning time [ms]", paths[4], scale=1e3, log=True)
    plot_vs_n(bench.summary, algos, "success_rate", "success rate [%]", paths[5], scale=100)
    return paths
