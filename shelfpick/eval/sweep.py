"""`shelfpick eval`: closed-loop retrievals on generated scenes, every algorithm on the same
scenes and seeds, laid out like the paper's Table 4.

Each episode's seed comes from (run seed, N, instance), the same for every algorithm, so
differences between algorithms are the algorithms'. Results go to the journal as each
episode finishes; the summary is always recomputed from the whole journal, so a resumed run
reports exactly what an uninterrupted one would. The journal (`journal.py`) records the run's
identity and refuses a resume with other arguments; Ctrl-C stops the sweep at once, keeping
every finished episode (`executors.py`). The result files are replaced whole, never half-written.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from shelfpick.bench.planners import scene_seed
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
from shelfpick.eval.executors import run_jobs
from shelfpick.eval.journal import Journal, episode_key, make_header, write_atomic

# The paper's real-robot results (Table 4): K and success at N = 5 / 8.
PAPER = {"local": {5: (1.43, 0.93), 8: (2.27, 0.83)}, "global": {5: (1.23, 0.90), 8: (1.80, 0.77)}}


def _episode(job: tuple) -> dict:
    n, instance, seed, algo, perception, config = job
    from shelfpick.datasets.generator import generate_scene
    from shelfpick.execution.episode import run_episode
    from shelfpick.execution.feasibility import target_alone_refusal

    scene = generate_scene(n, seed, config)
    r = run_episode(scene, algo, config, perception=perception, seed=seed)
    # a failure on a scene whose target the arm cannot take even alone, at its true pose, says
    # nothing about the planner or the perception: the summary counts those scenes apart
    unreachable = None if r.success else target_alone_refusal(scene, config, seed)
    return {
        "key": episode_key(n, instance, algo, perception),
        "n": n,
        "instance": instance,
        "scene_seed": seed,
        "algorithm": algo,
        "perception": perception,
        "success": r.success,
        "cause": r.cause,
        "K": r.k,
        "unreachable": unreachable,
        "planning_time_s": r.planning_time_s,
        "motion_time_s": r.motion_time_s,
        "perception_time_s": r.perception_time_s,
        "sim_time_s": r.sim_time_s,
        "wall_time_s": r.wall_time_s,
    }


def wilson(successes: int, total: int, z: float) -> tuple[float, float]:
    """The Wilson score interval: sound at 0 % and 100 %, unlike the normal approximation."""
    if total == 0:
        return (math.nan, math.nan)
    p = successes / total
    d = 1 + z * z / total
    centre = (p + z * z / (2 * total)) / d
    half = z * math.sqrt(p * (1 - p) / total + z * z / (4 * total * total)) / d
    return (max(0.0, centre - half), min(1.0, centre + half))


@dataclass
class Sweep:
    rows: list[dict]
    summary: list[dict]
    settings: dict


def summarise(rows: list[dict], ns: list[int], algos: list[str], z: float) -> list[dict]:
    out = []
    for a in algos:
        for n in ns:
            sel = [r for r in rows if r["algorithm"] == a and r["n"] == n]
            ok = [r for r in sel if r["success"]]
            k_mean, k_std = mean_std([r["K"] for r in ok])
            lo, hi = wilson(len(ok), len(sel), z)
            causes = failure_causes(sel)
            # rows journalled before the check existed carry no flag: counted as reachable
            reach, rate_reach = success_where_reachable(sel, lambda r: not r.get("unreachable"))
            out.append(
                {
                    "algorithm": a,
                    "n": n,
                    "episodes": len(sel),
                    "success_rate": len(ok) / len(sel) if sel else None,
                    "ci_low": lo,
                    "ci_high": hi,
                    "k_mean": k_mean,
                    "k_std": k_std,
                    "reachable": reach,
                    "success_reachable": rate_reach,
                    "planning_median_s": quantile([r["planning_time_s"] for r in sel], 0.5),
                    "perception_median_s": quantile([r["perception_time_s"] for r in sel], 0.5),
                    "wall_median_s": quantile([r["wall_time_s"] for r in sel], 0.5),
                    "failure_causes": causes,
                }
            )
    return out


def run(
    ns: list[int],
    instances: int,
    seed: int,
    algos: list[str],
    perception: str,
    config: Config,
    executor: str,
    workers: int,
    out: Path,
    resume: bool,
    address: str | None = None,
    progress: bool = True,
) -> Sweep:
    header = make_header(seed, perception, config.model_dump(), {"n": ns, "instances": instances, "algorithms": algos})
    jobs = [(n, i, scene_seed(seed, n, i), a, perception, config) for n in ns for i in range(instances) for a in algos]
    with Journal(out, header, resume) as journal:
        todo = [j for j in jobs if episode_key(j[0], j[1], j[3], j[4]) not in journal.done]
        bar = tqdm(total=len(jobs), initial=len(jobs) - len(todo), desc="eval", unit="episode", disable=not progress)

        def record(row: dict) -> None:
            journal.append(row)
            bar.update(1)

        try:
            run_jobs(_episode, todo, executor, workers, record, address)
        finally:
            bar.close()
        wanted = {episode_key(j[0], j[1], j[3], j[4]) for j in jobs}
        rows = sorted(
            (r for r in journal.rows if r["key"] in wanted), key=lambda r: (r["n"], r["instance"], r["algorithm"])
        )
    settings = {
        "n": ns,
        "instances": instances,
        "seed": seed,
        "algorithms": algos,
        "perception": perception,
        "executor": executor,
        "workers": workers,
        "noise": config.pipeline.noise.model_dump(),
        "confidence": config.bench.eval.confidence,
        "appearance": config.sim.appearance.mode,
        "textures": config.sim.appearance.textures,
        "detector": config.perception.detector,
    }
    return Sweep(rows, summarise(rows, ns, algos, config.bench.eval.z), settings)


def table(s: Sweep) -> str:
    """Rows per algorithm, a K and a success column per N, as in the paper's Table 4."""
    ns = s.settings["n"]
    header = ["algorithm"] + [c for n in ns for c in (f"K (N={n})", f"success (N={n})")] + ["paper (real robot)"]
    rows = []
    for a in s.settings["algorithms"]:
        cells = [a]
        for n in ns:
            e = next(x for x in s.summary if x["algorithm"] == a and x["n"] == n)
            cells.append(f"{fmt(e['k_mean'])} ({fmt(e['k_std'])})")
            cells.append(
                f"{fmt(e['success_rate'], 0, 100, '%')} [{fmt(e['ci_low'], 0, 100)}–{fmt(e['ci_high'], 0, 100)}]"
            )
        paper = PAPER.get(a)
        cells.append(", ".join(f"N={n}: K {k}, {p * 100:.0f}%" for n, (k, p) in paper.items()) if paper else "")
        rows.append(cells)
    text = markdown_table(header, rows)
    text += (
        f"\n\nSuccess with its {s.settings['confidence'] * 100:.0f} % Wilson interval; K mean (std) over "
        f"successful episodes; perception: {s.settings['perception']}."
    )
    reach = [
        f"{e['algorithm']} N={e['n']}: {fmt(e['success_reachable'], 0, 100, '%')} of {e['reachable']}"
        for e in s.summary
        if e["reachable"] < e["episodes"]
    ]
    if reach:
        text += (
            "\n\nSuccess where the arm can take the target at all (alone in the shelf, at its true pose): "
            + ", ".join(reach)
            + "."
        )
    return text + cause_lines(s.summary)


def write(s: Sweep, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # as bench's write_results, but each file replaced whole (a temporary file renamed into place)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "results.json", out / "results.csv", out / "summary.md"]
    write_atomic(paths[0], json.dumps({"settings": s.settings, "summary": s.summary, "rows": s.rows}, indent=1))
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=list(s.rows[0]))
    w.writeheader()
    w.writerows(s.rows)
    write_atomic(paths[1], buf.getvalue())
    write_atomic(paths[2], table(s) + "\n")
    fig, (ax_s, ax_k) = plt.subplots(1, 2, figsize=(10, 4))
    for a in s.settings["algorithms"]:
        pts = [e for e in s.summary if e["algorithm"] == a and e["success_rate"] is not None]
        ns = [e["n"] for e in pts]
        rate = [e["success_rate"] * 100 for e in pts]
        err = [
            [(e["success_rate"] - e["ci_low"]) * 100 for e in pts],
            [(e["ci_high"] - e["success_rate"]) * 100 for e in pts],
        ]
        ax_s.errorbar(ns, rate, yerr=err, marker="o", capsize=3, label=a)
        kp = [(e["n"], e["k_mean"]) for e in pts if e["k_mean"] is not None]
        if kp:
            ax_k.plot(*zip(*kp), marker="o", label=a)
    ax_s.set_xlabel("number of objects N")
    ax_s.set_ylabel("success rate [%]")
    ax_k.set_xlabel("number of objects N")
    ax_k.set_ylabel("mean K (successes)")
    for ax in (ax_s, ax_k):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"closed loop, perception: {s.settings['perception']}")
    fig.tight_layout()
    png = out / "success_and_k_vs_n.png"
    image = io.BytesIO()
    fig.savefig(image, format="png", dpi=110)
    plt.close(fig)
    write_atomic(png, image.getvalue())
    return paths + [png]
