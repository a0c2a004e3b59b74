"""`shelfpick bench sim`: whole retrievals in physics on generated scenes (the paper's Table 3,
Fig. 10b). Episodes run in a process pool, one PyBullet world each; every episode's seed is
derived from (run seed, N, instance), so results do not depend on the number of workers.
"""

from __future__ import annotations

from collections.abc import Sequence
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
from shelfpick.eval.executors import run_in_order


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
        # plan-once: plans made again after removals (sim.replan), and those that replaced the plan
        "replans": len(r.replans),
        "replans_adopted": sum(p.adopted for p in r.replans),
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
    # one process per episode (run_in_order): nothing an episode leaves in PyBullet or OMPL can
    # reach the next, and a Ctrl-C stops the run at once
    with tqdm(total=len(jobs), desc="bench sim", unit="episode", disable=not progress) as bar:
        rows = run_in_order(_episode, jobs, workers, bar.update)
    settings = {"n": ns, "instances": instances, "seed": seed, "algorithms": algorithms, "workers": workers}
    return SimBench(rows, summarise(rows, ns, algorithms), settings)


def summarise(rows: list[dict], ns: Sequence[int], algorithms: Sequence[str]) -> list[dict]:
    """One summary row per (algorithm, N) that has episodes among the rows (merged runs need
    not have run every algorithm at every N)."""
    summary = []
    for a in algorithms:
        for n in ns:
            sel = [r for r in rows if r["algorithm"] == a and r["n"] == n]
            if not sel:
                continue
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
    return summary


@dataclass
class KComparison:
    """The paper's claim that GlobalSearch never removes more than LocalSearch, on the scenes
    both solved: how many, in how many `better` removed no more, and the others as
    (N, instance, scene seed, K of `better`, K of `than`)."""

    both: int
    holds: int
    exceptions: list[tuple[int, int, int, int, int]]


def k_comparison(rows: list[dict], better: str = "global", than: str = "local") -> KComparison | None:
    """`better` against `than` on the scenes both solved; None unless both ran."""
    solved: dict[str, dict[tuple[int, int], dict]] = {better: {}, than: {}}
    for r in rows:
        if r["algorithm"] in solved and r["success"]:
            solved[r["algorithm"]][(r["n"], r["instance"])] = r
    if not {r["algorithm"] for r in rows} >= {better, than}:
        return None
    both = sorted(solved[better].keys() & solved[than].keys())
    worse = [
        (n, i, solved[better][(n, i)]["scene_seed"], solved[better][(n, i)]["removed"], solved[than][(n, i)]["removed"])
        for n, i in both
        if solved[better][(n, i)]["removed"] > solved[than][(n, i)]["removed"]
    ]
    return KComparison(len(both), len(both) - len(worse), worse)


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
        note = f"global removed no more than local in {compared.holds} of the {compared.both} scenes both solved"
        more = "; ".join(
            f"N={n} instance {i} (scene seed {seed}): global K={kg}, local K={kl}"
            for n, i, seed, kg, kl in compared.exceptions
        )
        notes.append(note + (f"; more in {more}." if more else "."))
    return text + "\n\n" + "\n".join(notes) + cause_lines(b.summary)


def merge(folders: Sequence[Path]) -> SimBench:
    """The runs of several `bench sim` output folders as one, summarised afresh: runs of the
    same scenes (same seed; each N's instances numbered alike) with different algorithms or
    sizes, so that they compare scene by scene. An episode measured in two folders, or runs
    of different seeds, are refused: the merged table would not say which it shows."""
    import json

    from shelfpick.errors import InputError

    if not folders:
        raise InputError("no bench sim folders given")
    rows: list[dict] = []
    seeds, ns, algorithms, instances = set(), [], [], 0
    where: dict[tuple[str, int, int], Path] = {}
    for folder in folders:
        path = Path(folder) / "results.json"
        try:
            data = json.loads(path.read_text())
            settings, found = data["settings"], data["rows"]
            seeds.add(settings["seed"])
        except FileNotFoundError:
            raise InputError("no results.json here: not a bench sim output folder", str(folder)) from None
        except (json.JSONDecodeError, KeyError, TypeError):
            raise InputError("results.json is not a bench sim result (settings, rows)", str(path)) from None
        if len(seeds) > 1:
            raise InputError(f"runs of different seeds ({sorted(seeds)}): their scenes differ", str(folder))
        instances = max(instances, int(settings.get("instances", 0)))
        for r in found:
            try:
                key = (r["algorithm"], r["n"], r["instance"])
            except (KeyError, TypeError):
                raise InputError("results.json rows lack algorithm, n or instance", str(path)) from None
            if key in where:
                raise InputError(
                    f"{key[0]} N={key[1]} instance {key[2]} is also in {where[key]}: an episode measured twice",
                    str(folder),
                )
            where[key] = Path(folder)
            rows.append(r)
            ns += [] if r["n"] in ns else [r["n"]]
            algorithms += [] if r["algorithm"] in algorithms else [r["algorithm"]]
    ns.sort()
    settings = {
        "n": ns,
        "instances": instances,
        "seed": seeds.pop(),
        "algorithms": algorithms,
        "merged from": [str(f) for f in folders],
    }
    return SimBench(rows, summarise(rows, ns, algorithms), settings)


def write(b: SimBench, out: Path) -> list[Path]:
    paths = write_results(out, b.settings, b.summary, b.rows, table(b))
    paths += [out / "success_vs_n.png", out / "time_vs_n.png"]
    algos = b.settings["algorithms"]
    plot_vs_n(b.summary, algos, "success_rate", "success rate [%]", paths[3], scale=100)
    plot_vs_n(b.summary, algos, "wall_median_s", "median episode wall time [s]", paths[4])
    return paths
