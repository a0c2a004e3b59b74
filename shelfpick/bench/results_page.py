"""docs/results.md from benchmark runs: `shelfpick report RUNS --results-page docs/results.md`.

Why a generator: figures copied by hand into a page drift away from the code that produced
them. Here every section is rebuilt from the `results.json` a benchmark wrote, states the
command that reproduces it (rebuilt from the run's own settings, so a quick run says it was
one) and the date that file was written, and lays our figures beside the seed paper's
(Lee, Nam, Park, Kim, IEEE Access 2022, Tables 2-4, Figs. 10-11). A paper value the paper
text available to the project does not give is marked as such, never filled in.

`make results` runs the benchmarks into RUNS (one folder per section, named as in SECTIONS)
and then this. A section whose folder is missing is taken from `MANUAL/<folder>.md` when that
exists (hand-written, and the page says so), else reported as not measured.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from shelfpick.bench.stats import fmt, markdown_table
from shelfpick.errors import InputError
from shelfpick.eval.sweep import PAPER as PAPER_TABLE4

NOT_FOUND = "n/f"
NOT_FOUND_NOTE = f"{NOT_FOUND}: not found in the paper text available; –: not in the paper (this project's)."
# the algorithms the paper reports (its own and its baselines [20], [29]); the others are ours
PAPER_ALGORITHMS = {"local", "global", "global-heuristic", "vfh2019", "graph2021"}

# Paper values the project has (Table 2: planning time of the paper's Python tree search,
# GlobalSearch, per N; Table 3: simulation). Table 4 is shelfpick.eval.sweep.PAPER.
PAPER_TABLE2_TIME_S = {"global": {7: 0.033, 10: 0.425, 13: 1.558, 16: 4.810}}
PAPER_TABLE3_SUCCESS = {"local": {7: 1.0, 10: 1.0, 13: 1.0, 16: 1.0}}
PAPER_TABLE3_PLANNING_S = {"global": {16: 10.3}}  # including motion planning


@dataclass
class Run:
    """One benchmark folder as written by `write_results`."""

    folder: Path
    settings: dict
    summary: list[dict]
    rows: list[dict]

    @property
    def date(self) -> str:
        stamp = (self.folder / "results.json").stat().st_mtime
        return datetime.fromtimestamp(stamp, UTC).strftime("%Y-%m-%d")


def load_run(folder: Path) -> Run | None:
    path = folder / "results.json"
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(f"results.json is not valid JSON ({exc.msg}, line {exc.lineno})", str(folder)) from None
    return Run(folder, data.get("settings", {}), data.get("summary", []), data.get("rows", []))


def _ints(values) -> str:
    return " ".join(str(v) for v in values)


def _paper(table: dict, algo: str, n: int, digits: int, scale: float = 1.0, unit: str = "") -> str:
    if algo not in PAPER_ALGORITHMS:
        return "–"
    value = table.get(algo, {}).get(n)
    return NOT_FOUND if value is None else fmt(value, digits, scale, unit)


def _row(summary: list[dict], algo: str, n: int) -> dict:
    return next((s for s in summary if s["algorithm"] == algo and s["n"] == n), {})


def _plot(
    series: dict[str, list[tuple[int, float]]],
    paper: dict[str, list[tuple[int, float]]],
    ylabel: str,
    path: Path,
    log: bool = False,
) -> None:
    """Our curves solid, the paper's points (where the project has them) as open markers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    for label, pts in series.items():
        if pts:
            (line,) = ax.plot(*zip(*pts), marker="o", label=label)
            if paper.get(label):
                ax.plot(
                    *zip(*paper[label]),
                    linestyle="--",
                    marker="s",
                    mfc="none",
                    color=line.get_color(),
                    label=f"{label} (paper)",
                )
    ax.set_xlabel("number of objects N")
    ax.set_ylabel(ylabel)
    if log:
        ax.set_yscale("log")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def _curve(summary: list[dict], algo: str, key: str, scale: float = 1.0) -> list[tuple[int, float]]:
    return [(s["n"], s[key] * scale) for s in summary if s["algorithm"] == algo and s.get(key) is not None]


def _header(run: Run, command: str) -> list[str]:
    return [f"Measured {run.date}: `{command}`", ""]


def planners_section(run: Run, img: Path) -> list[str]:
    s = run.settings
    cmd = f"shelfpick bench planners --n {_ints(s['n'])} --instances {s['instances']} --seed {s['seed']}"
    cmd += f" --algo {_ints(s['algorithms'])}"
    out = _header(run, cmd)
    header = [
        "algorithm",
        "N",
        "success",
        "success (paper)",
        "K = K*",
        "K mean (std)",
        "K mean (paper)",
        "median time",
        "time (paper)",
    ]
    rows = []
    for a in s["algorithms"]:
        for n in s["n"]:
            e = _row(run.summary, a, n)
            rows.append(
                [
                    a,
                    str(n),
                    fmt(e.get("success_rate"), 0, 100, "%"),
                    _paper({}, a, n, 0),
                    fmt(e.get("optimal_rate"), 0, 100, "%"),
                    f"{fmt(e.get('k_mean'))} ({fmt(e.get('k_std'))})",
                    _paper({}, a, n, 2),
                    fmt(e.get("time_median_s"), 2, 1e3, " ms"),
                    _paper(PAPER_TABLE2_TIME_S, a, n, 3, 1, " s"),
                ]
            )
    out += [markdown_table(header, rows), ""]
    out += [
        "Times are per scene and include building the scene's model. K mean is over each planner's own "
        "successes, so compare planners through `K = K*`. The paper's times are its Python tree search "
        "(GlobalSearch) on its own machine. " + NOT_FOUND_NOTE,
        "",
    ]
    names = {
        "fig10a_k_vs_n.png": ("k_mean", 1.0, "mean removals K (successes)", False, {}),
        "fig11_time_vs_n.png": (
            "time_median_s",
            1e3,
            "median planning time [ms]",
            True,
            {a: [(n, t * 1e3) for n, t in v.items()] for a, v in PAPER_TABLE2_TIME_S.items()},
        ),
        "planners_success_vs_n.png": ("success_rate", 100.0, "success rate [%]", False, {}),
    }
    for name, (key, scale, ylabel, log, paper) in names.items():
        _plot({a: _curve(run.summary, a, key, scale) for a in s["algorithms"]}, paper, ylabel, img / name, log)
        out += [f"![{name[:-4]}](img/{name})", ""]
    out += [
        "Our curves for the paper's Figs. 10a and 11 (its planner comparisons against N): the paper's "
        "curve values are not in the paper text available, so only the points quoted above are drawn "
        "beside ours (open markers).",
        "",
    ]
    return out


def planners_large_section(run: Run, img: Path) -> list[str]:
    s = run.settings
    cmd = (
        f"shelfpick bench planners --n {_ints(s['n'])} --width {s['width']:g} --instances {s['instances']} "
        f"--seed {s['seed']} --algo {_ints(s['algorithms'])}"
    )
    from shelfpick.bench.planners import PlannerBench, table

    return _header(run, cmd) + [table(PlannerBench(run.rows, run.summary, s)), ""]


def sim_section(run: Run, img: Path) -> list[str]:
    s = run.settings
    cmd = (
        f"shelfpick bench sim --n {_ints(s['n'])} --instances {s['instances']} --seed {s['seed']} "
        f"--algo {_ints(s['algorithms'])} --workers {s['workers']}"
    )
    out = _header(run, cmd)
    algos = list(s["algorithms"]) + [a for a in PAPER_TABLE3_PLANNING_S if a not in s["algorithms"]]
    header = [
        "algorithm",
        "N",
        "success",
        "success (paper)",
        "K mean (std)",
        "planning (median)",
        "planning incl. motion (paper)",
        "grasp motion plan (median)",
        "episode wall (median / max)",
    ]
    rows = []
    for a in algos:
        for n in s["n"]:
            e = _row(run.summary, a, n)
            ours = bool(e)
            rows.append(
                [
                    a,
                    str(n),
                    fmt(e.get("success_rate"), 0, 100, "%") if ours else "not run",
                    _paper(PAPER_TABLE3_SUCCESS, a, n, 0, 100, "%"),
                    f"{fmt(e.get('k_mean'))} ({fmt(e.get('k_std'))})" if ours else "",
                    fmt(e.get("planning_median_s"), 1, 1e3, " ms") if ours else "",
                    _paper(PAPER_TABLE3_PLANNING_S, a, n, 1, 1, " s"),
                    fmt(e.get("grasp_planning_median_s"), 2, 1, " s") if ours else "",
                    f"{fmt(e.get('wall_median_s'), 1, 1, ' s')} / {fmt(e.get('wall_max_s'), 1, 1, ' s')}"
                    if ours
                    else "",
                ]
            )
    out += [markdown_table(header, rows), "", NOT_FOUND_NOTE, ""]
    from shelfpick.bench.sim import SimBench, table

    out += ["The benchmark's full table:", "", table(SimBench(run.rows, run.summary, s)), ""]
    name = "fig10b_sim_success_vs_n.png"
    paper = {a: [(n, v * 100) for n, v in d.items()] for a, d in PAPER_TABLE3_SUCCESS.items()}
    _plot(
        {a: _curve(run.summary, a, "success_rate", 100.0) for a in s["algorithms"]},
        paper,
        "success rate in physics [%]",
        img / name,
    )
    out += [f"![{name[:-4]}](img/{name})", ""]
    return out


def eval_section(run: Run, img: Path) -> list[str]:
    s = run.settings
    cmd = (
        f"shelfpick eval --n {_ints(s['n'])} --instances {s['instances']} --seed {s['seed']} "
        f"--algo {_ints(s['algorithms'])} --perception {s['perception']} --workers {s['workers']}"
    )
    if s.get("appearance", "flat") != "flat":
        cmd += f" --appearance {s['appearance']}"
    if s.get("textures"):
        cmd += f" --textures {s['textures']}"
    if s.get("detector", "geometric") != "geometric":
        cmd += f" --detector {s['detector']}"
    out = _header(run, cmd)
    header = ["algorithm"] + [
        c for n in s["n"] for c in (f"K (N={n})", f"K paper (N={n})", f"success (N={n})", f"success paper (N={n})")
    ]
    rows = []
    for a in s["algorithms"]:
        cells = [a]
        for n in s["n"]:
            e = _row(run.summary, a, n)
            k, p = PAPER_TABLE4.get(a, {}).get(n, (None, None))
            cells += [
                f"{fmt(e.get('k_mean'))} ({fmt(e.get('k_std'))})",
                _paper({a: {n: k}}, a, n, 2),
                f"{fmt(e.get('success_rate'), 0, 100, '%')} [{fmt(e.get('ci_low'), 0, 100)}–"
                f"{fmt(e.get('ci_high'), 0, 100)}]",
                _paper({a: {n: p}}, a, n, 0, 100, "%"),
            ]
        rows.append(cells)
    out += [markdown_table(header, rows), ""]
    out += [
        f"Success with its {s.get('confidence', 0.95) * 100:.0f} % Wilson interval; K mean (std) over each "
        "algorithm's own successes. The paper's figures are its real-robot experiments (Table 4); "
        "`optimal` and `robust` are this project's (–). " + NOT_FOUND_NOTE,
        "",
    ]
    for png in sorted(run.folder.glob("*.png")):
        name = f"{run.folder.name}_{png.name}"
        shutil.copyfile(png, img / name)
        out += [f"![{png.stem}](img/{name})", ""]
    return out


def perception_section(run: Run, img: Path) -> list[str]:
    s = run.settings
    cams = " ".join(f"--camera {c}" for c in s.get("cameras", []))
    # a textures folder implies the printed appearance: the command names the folder alone
    look = f"--textures {s['textures']}" if s.get("textures") else f"--appearance {s.get('appearance', 'flat')}"
    if s.get("lighting") == "random":
        look += " --lighting random"
    cmd = (
        f"shelfpick bench perception --n {_ints(s['n'])} --instances {s['instances']} --seed {s['seed']} "
        f"--format {s['format']} --workers {s['workers']} --detector {' '.join(s.get('detectors', ['geometric']))} "
        f"{look} {cams}"
    ).strip()
    from shelfpick.bench.perception import PerceptionBench, table

    return _header(run, cmd) + [
        table(PerceptionBench(run.rows, run.summary, s)),
        "",
        "Not in the paper (it reports no perception figures).",
        "",
    ]


def retrieve_section(run: Run, img: Path) -> list[str]:
    s = run.settings
    cmd = (
        f"shelfpick bench retrieve --n {s['n']} --seeds {_ints(s['seeds'])} --algo {s['algorithm']} "
        f"--perception {s['perception']} --target {s['wall_target_s']:g}"
    )
    from shelfpick.bench.episode_time import EpisodeTimes, table

    return _header(run, cmd) + [table(EpisodeTimes(run.rows, run.summary, s)), ""]


def motion_section(run: Run, img: Path) -> list[str]:
    s = run.settings
    cmd = (
        f"shelfpick bench motion --grasp-n {s['grasp_n']} --plan-n {_ints(s['plan_n'])} "
        f"--instances {s['instances']} --seed {s['seed']} --world {' '.join(s['worlds'])}"
    )
    from shelfpick.bench.motion import MotionBench, table

    lines = _header(run, cmd) + [table(MotionBench(run.rows, run.summary, s)), ""]
    plot = run.folder / "motion_times.png"
    if plot.exists():
        shutil.copyfile(plot, img / "bench_motion_times.png")
        lines += ["![bench_motion_times](img/bench_motion_times.png)", ""]
    return lines


def twin_section(run: Run, img: Path) -> list[str]:
    s = run.settings
    cmd = (
        f"shelfpick bench twin --n {_ints(s['n'])} --instances {s['instances']} --seed {s['seed']} "
        f"--algo {s['algorithm']} --workers {s['workers']}"
    )
    from shelfpick.bench.twin import TwinBench, table

    return _header(run, cmd) + [
        table(TwinBench(run.rows, run.summary, s)),
        "",
        "Not in the paper (it has no digital twin of a recording).",
        "",
    ]


@dataclass
class Section:
    folder: str
    title: str
    render: Callable[[Run, Path], list[str]]


SECTIONS = [
    Section("bench-planners", "Planning on generated scenes (the paper's Table 2, Figs. 10a and 11)", planners_section),
    Section("bench-planners-n32", "Larger shelves: N = 32 on a 1.0 m shelf", planners_large_section),
    Section("bench-planners-n50", "Larger shelves: N = 50 on a 1.5 m shelf", planners_large_section),
    Section("bench-sim", "Whole retrievals in physics (the paper's Table 3, Fig. 10b)", sim_section),
    Section("eval-noise", "Closed loop under pose noise (the paper's Table 4)", eval_section),
    Section("eval-sim-camera", "Closed loop with the camera in it", eval_section),
    Section("eval-printed", "Closed loop on printed objects", eval_section),
    Section("bench-perception", "Perception against ground truth", perception_section),
    Section("bench-perception-printed", "Perception of printed objects (built-in prints)", perception_section),
    Section("bench-perception-photos", "Perception of objects wearing photographs", perception_section),
    Section("bench-retrieve", "One closed-loop episode at a time", retrieve_section),
    Section("bench-motion", "Motion planning in each motion world (PyBullet, compiled)", motion_section),
    Section("bench-twin", "From a recording to its digital twin: run --execute", twin_section),
]


def build_page(runs: Path, img: Path, manual: Path | None = None) -> str:
    """The page's Markdown; plots are written into `img` (linked as img/NAME)."""
    if not runs.is_dir():
        raise InputError("not a folder", str(runs))
    img.mkdir(parents=True, exist_ok=True)
    lines = [
        "# Results",
        "",
        "Measured figures of shelfpick beside the seed paper's (Lee, Nam, Park, Kim, IEEE Access 2022). "
        "This page is generated by `make results` (`shelfpick report RUNS --results-page docs/results.md`); "
        "each section names the command that reproduces it and the date it was measured. All runs are on "
        "a 2-core machine; the paper's on its own hardware, so compare times by their trend, not their size.",
        "",
        "The paper's values used here: Table 4's real-robot K and success of LocalSearch and GlobalSearch "
        "at N = 5 and 8; Table 2's planning time of its Python tree search (GlobalSearch) at N = 7, 10, 13 "
        "and 16; in simulation, LocalSearch's 100 % success at N = 7, 10, 13 and 16 and GlobalSearch's "
        "10.3 s planning time at N = 16, motion planning included. They are the figures the project has "
        "quoted from the paper; every other paper cell is marked n/f (not found in the paper text "
        "available), and so are the curve values of Figs. 10 and 11.",
        "",
    ]
    for sec in SECTIONS:
        lines += [f"## {sec.title}", ""]
        run = load_run(runs / sec.folder)
        fallback = manual / f"{sec.folder}.md" if manual is not None else None
        if run is not None:
            lines += sec.render(run, img)
        elif fallback is not None and fallback.exists():
            lines += [
                "*Hand-written: no run of this section in the results folder yet; `make results` replaces it.*",
                "",
                fallback.read_text().strip(),
                "",
            ]
        else:
            lines += ["Not measured in this results folder.", ""]
    return "\n".join(lines).rstrip() + "\n"


def write_page(runs: Path, out: Path) -> Path:
    """Write the page at `out`, its plots in `out`'s folder under img/, hand-written fallbacks
    from results-manual/ beside it."""
    from shelfpick.outputs import atomic_write_text

    out.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write_text(out, build_page(runs, out.parent / "img", out.parent / "results-manual"))
