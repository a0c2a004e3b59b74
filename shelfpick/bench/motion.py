"""`shelfpick bench motion`: what motion planning costs in each motion world (issue 20).

Two measurements on the same generated scenes, once per world of `sim.motion.world`:

- one grasp: for every object of an N-object scene that the planar model lets out, its grasp
  planned once from home along its first direction try (checked IK, the straight approach, lift
  and retreat, RRTConnect to the pre-grasp pose), timed on its own, found or not;
- a whole `plan --motion --algo global` per scene at each N given, the hook's planning included.

Times are wall-clock on this machine, and the process's CPU time beside them (the wall time of a
run that shares the cores grows with the other jobs, its CPU time much less);
the hook's planning time of a plan is the planner's own (`planning_time_s`); the answers (grasp found or not, plan and K) are listed
beside them, so a faster world that answers differently shows.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from shelfpick.bench.planners import scene_seed
from shelfpick.bench.plots import write_results
from shelfpick.bench.stats import fmt, markdown_table, quantile
from shelfpick.config import Config
from shelfpick.datasets.generator import generate_scene


@dataclass
class MotionBench:
    rows: list[dict]
    summary: list[dict]
    settings: dict


def _in_world(config: Config, world: str) -> Config:
    motion = config.sim.motion.model_copy(update={"world": world})
    return config.model_copy(update={"sim": config.sim.model_copy(update={"motion": motion})})


def _grasp_rows(scene, config: Config, world: str, seed: int, instance: int, scene_s: int) -> list[dict]:
    from shelfpick.execution.collision import compiled, planning, pose_arm
    from shelfpick.execution.feasibility import direction_rng, direction_tries
    from shelfpick.execution.grasping import plan_grasp
    from shelfpick.execution.motion import MotionError, PlanStats, seed_ompl
    from shelfpick.execution.planning_world import planning_world
    from shelfpick.execution.world import SimWorld
    from shelfpick.planning.model import GraspModel

    seed_ompl(seed)
    model = GraspModel(scene, config)
    home = np.array(config.sim.robot.home)
    rows = []
    with SimWorld(scene, config, seen=False) as w:
        if compiled(w):
            planning_world(w)  # built once per world, before the timed grasps (as once per belief)
        for q in range(model.n):
            if not model.graspable(q, model.all):
                continue
            tries = direction_tries(model, q, model.all, config)
            if not tries:
                continue
            obj = scene.objects[q]
            t0, c0 = time.perf_counter(), time.process_time()
            with planning(w):
                pose_arm(w, home)
                try:
                    plan_grasp(w, obj, tries[0], home, config, direction_rng(seed, model, q, (), tries[0]), PlanStats())
                    found, why = True, None
                except MotionError as exc:
                    found, why = False, str(exc)
            rows.append(
                {
                    "kind": "grasp",
                    "world": world,
                    "n": len(scene.objects),
                    "instance": instance,
                    "scene_seed": scene_s,
                    "object": obj.id,
                    "time_s": time.perf_counter() - t0,
                    "cpu_s": time.process_time() - c0,
                    "found": found,
                    "removed": None,
                    "reason": why,
                }
            )
    return rows


def _plan_row(scene, config: Config, world: str, seed: int, instance: int, scene_s: int) -> dict:
    from shelfpick.execution.feasibility import MotionFeasibility
    from shelfpick.execution.motion import seed_ompl
    from shelfpick.execution.world import SimWorld
    from shelfpick.planning.policies import plan_with

    seed_ompl(seed)
    t0, c0 = time.perf_counter(), time.process_time()
    with SimWorld(scene, config, seen=False) as w:
        r = plan_with("global", scene, config, feasible=MotionFeasibility(w, config, seed))
    cpu = time.process_time() - c0
    return {
        "kind": "plan",
        "world": world,
        "n": len(scene.objects),
        "instance": instance,
        "scene_seed": scene_s,
        "object": None,
        "time_s": r.planning_time_s,
        "wall_s": time.perf_counter() - t0,
        "cpu_s": cpu,
        "found": r.valid,
        "removed": r.sequence if r.valid else None,
        "reason": r.reason,
    }


def run(
    grasp_n: int,
    plan_ns: list[int],
    instances: int,
    seed: int,
    worlds: list[str],
    config: Config,
    progress: bool = True,
) -> MotionBench:
    from shelfpick.execution import line_newton

    # numba loads its compiled kernels at their first call in a process (0.3-0.5 s): not a
    # grasp's cost, so done before any timing
    line_newton.compile_kernels()
    rows: list[dict] = []
    bar = tqdm(
        total=len(worlds) * instances * (1 + len(plan_ns)), desc="bench motion", unit="scene", disable=not progress
    )
    for world in worlds:
        cfg = _in_world(config, world)
        for i in range(instances):
            s = scene_seed(seed, grasp_n, i)
            rows += _grasp_rows(generate_scene(grasp_n, s, cfg), cfg, world, seed, i, s)
            bar.update(1)
            for n in plan_ns:
                s = scene_seed(seed, n, i)
                rows.append(_plan_row(generate_scene(n, s, cfg), cfg, world, seed, i, s))
                bar.update(1)
    bar.close()
    for r in rows:
        r.setdefault("wall_s", r["time_s"])
    summary = summarise(rows, worlds, grasp_n, plan_ns)
    settings = {"grasp_n": grasp_n, "plan_n": plan_ns, "instances": instances, "seed": seed, "worlds": worlds}
    return MotionBench(rows, summary, settings)


def summarise(rows: list[dict], worlds: list[str], grasp_n: int, plan_ns: list[int]) -> list[dict]:
    out = []
    for world in worlds:
        for kind, n in [("grasp", grasp_n)] + [("plan", m) for m in plan_ns]:
            sel = [r for r in rows if r["world"] == world and r["kind"] == kind and r["n"] == n]
            times = [r["time_s"] for r in sel]
            cpu = [r["cpu_s"] for r in sel]
            out.append(
                {
                    "world": world,
                    "kind": kind,
                    "n": n,
                    "count": len(sel),
                    "found": sum(bool(r["found"]) for r in sel),
                    "time_median_s": quantile(times, 0.5),
                    "time_p95_s": quantile(times, 0.95),
                    "time_mean_s": float(np.mean(times)) if times else None,
                    "time_max_s": max(times) if times else None,
                    "cpu_median_s": quantile(cpu, 0.5),
                    "cpu_p95_s": quantile(cpu, 0.95),
                }
            )
    return out


def agreement(rows: list[dict], worlds: list[str]) -> dict[str, float | None]:
    """Per measurement kind, the share of cases (same scene, object) on which every world gave
    the same answer: grasp found or not, the same removal sequence."""
    out: dict[str, float | None] = {}
    for kind in ("grasp", "plan"):
        keyed: dict[tuple, dict[str, object]] = {}
        for r in rows:
            if r["kind"] == kind:
                answer = r["found"] if kind == "grasp" else (tuple(r["removed"]) if r["removed"] else None)
                keyed.setdefault((r["n"], r["instance"], r["object"]), {})[r["world"]] = answer
        full = [v for v in keyed.values() if len(v) == len(worlds)]
        out[kind] = sum(len(set(v.values())) == 1 for v in full) / len(full) if full else None
    return out


def table(bench: MotionBench) -> str:
    header = [
        "world",
        "measurement",
        "N",
        "cases",
        "found / planned",
        "median",
        "p95",
        "mean",
        "max",
        "CPU median",
        "CPU p95",
    ]
    rows = []
    for s in bench.summary:
        what = (
            "one grasp (IK, approach, retreat, RRTConnect)" if s["kind"] == "grasp" else "plan --motion --algo global"
        )
        rows.append(
            [
                s["world"],
                what,
                str(s["n"]),
                str(s["count"]),
                str(s["found"]),
                fmt(s["time_median_s"], 1, 1e3, " ms"),
                fmt(s["time_p95_s"], 1, 1e3, " ms"),
                fmt(s["time_mean_s"], 1, 1e3, " ms"),
                fmt(s["time_max_s"], 1, 1e3, " ms"),
                fmt(s["cpu_median_s"], 1, 1e3, " ms"),
                fmt(s["cpu_p95_s"], 1, 1e3, " ms"),
            ]
        )
    same = agreement(bench.rows, bench.settings["worlds"])
    note = (
        "\n\nmedian, p95, mean, max: wall time; CPU: the process's CPU time, which other jobs on the "
        "machine inflate less."
    )
    if len(bench.settings["worlds"]) > 1:
        note += (
            "\n\nSame answer in every world: grasps "
            + fmt(same["grasp"], 1, 100, " %")
            + ", plans (removal sequence) "
            + fmt(same["plan"], 1, 100, " %")
        )
    return markdown_table(header, rows) + note


def write(bench: MotionBench, out: Path) -> list[Path]:
    paths = write_results(out, bench.settings, bench.summary, bench.rows, table(bench))
    plot = out / "motion_times.png"
    _plot(bench, plot)
    return [*paths, plot]


def _plot(bench: MotionBench, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = [("grasp", bench.settings["grasp_n"])] + [("plan", n) for n in bench.settings["plan_n"]]
    fig, axes = plt.subplots(1, len(groups), figsize=(4 * len(groups), 4))
    for ax, (kind, n) in zip(np.atleast_1d(axes), groups):
        data = [
            [r["time_s"] * 1e3 for r in bench.rows if r["kind"] == kind and r["n"] == n and r["world"] == w]
            for w in bench.settings["worlds"]
        ]
        ax.boxplot(data, tick_labels=bench.settings["worlds"])
        ax.set_yscale("log")
        ax.set_ylabel("time [ms]")
        ax.set_title(f"one grasp, N = {n}" if kind == "grasp" else f"plan --motion global, N = {n}", fontsize=9)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
