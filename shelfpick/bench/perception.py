"""`shelfpick bench perception`: generated scenes recorded to a bag, perceived, and compared
with the ground truth.

Detections are matched to true objects by the simulator's segmentation: the object most of a
detection's pixels show is the one it claims to be, and it counts as found when its centre is
also within `bench.perception.match_distance`. Recall is over objects the camera sees at least
`min_visible` of (a fully hidden object cannot be perceived by anything); precision is over all
detections. The plan made on the perceived scene is checked on the true scene with the same
model, after mapping ids through the matching.
"""

from __future__ import annotations

import contextlib
import math
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from shelfpick.bench.planners import scene_seed
from shelfpick.bench.plots import plot_vs_n, write_results
from shelfpick.bench.stats import fmt, markdown_table, quantile
from shelfpick.config import Config
from shelfpick.datasets.bag_formats import BAG_FORMATS
from shelfpick.eval.executors import process_pool
from shelfpick.perception.perceive import yaw_error
from shelfpick.planning.margin_plan import plan_with_margin


def _size_error(true, seen, yaw_gap_deg: float) -> list[float]:
    if true.shape == "box" and seen.shape == "box":
        a, b, h = seen.size
        if 45.0 < yaw_gap_deg % 180.0 < 135.0:  # the fit's local axes are the truth's turned 90°
            a, b = b, a
        return [abs(a - true.size[0]), abs(b - true.size[1]), abs(h - true.size[2])]
    if true.shape != "box" and seen.shape != "box":
        return [abs(seen.radius - true.radius), abs(seen.height - true.height)]
    return []


def _evaluate(args) -> list[dict]:
    """One scene recorded once, then perceived by each detector: the detectors see the same frames."""
    n, instance, seed, config, fmt_bag, detectors = args
    from shelfpick.datasets.generator import generate_scene

    truth = generate_scene(n, seed, config)
    shot, frames = record_and_read(truth, seed, config, fmt_bag)
    return [score_views(n, instance, seed, _with_detector(config, d), truth, shot, frames)[0] for d in detectors]


def record_and_read(truth, seed: int, config: Config, fmt_bag: str = "ros2"):
    """`truth` recorded with `bench.perception.cameras` (with each object's visible share), written
    to a bag and read back: (the shot, the frames as a bag reader gives them)."""
    from shelfpick.datasets.bag_reader import read_bag
    from shelfpick.datasets.bag_writer import write_bag
    from shelfpick.execution.recording import record_scene

    cameras: list[str] = list(config.bench.perception.cameras)
    shot = record_scene(truth, config, cameras, seed, visibility=True)
    tmp = Path(tempfile.mkdtemp(prefix="shelfpick-bench-"))
    try:
        bag = tmp / ("scene" + BAG_FORMATS[fmt_bag].suffix)
        write_bag(bag, shot.recording, fmt_bag, config.perception.topics, config.camera.frame_ids)
        frames = read_bag(bag, config.perception.topics, config.camera.frame_ids).frames
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return shot, frames


# the detectors this process has perceived a frame with once, untimed (warm_up)
_warmed: set[str] = set()


def warm_up(frame, config: Config) -> None:
    """One frame detected untimed the first time a process uses a detector: loading its weights,
    the first imports and torch's first pass are the process's start, not a frame's perception
    (they made the first scene of a run several times slower than the rest)."""
    from shelfpick.errors import PerceptionError
    from shelfpick.perception.perceive import detect

    if config.perception.detector in _warmed:
        return
    with contextlib.suppress(PerceptionError):  # the timed perception meets it again and reports it
        detect(frame, config)
    _warmed.add(config.perception.detector)


def score_views(n: int, instance: int, seed: int, config: Config, truth, shot, frames):
    """One detector's perception of a recorded scene, matched against the truth: (the row, the
    perception result, None when it made no scene)."""
    from shelfpick.errors import PerceptionError
    from shelfpick.execution.perceivers import target_photo
    from shelfpick.perception.perceive import perceive_views
    from shelfpick.planning.model import GraspModel
    from shelfpick.planning.runner import plan_scene

    if frames:
        warm_up(frames[0], config)

    bc = config.bench.perception
    seen_ids = {oid for oid, f in shot.visible.items() if f >= bc.min_visible}
    row = {
        "detector": config.perception.detector,
        "n": n,
        "instance": instance,
        "scene_seed": seed,
        "visible_objects": len(seen_ids),
        "target_visible": truth.target in seen_ids,
        "k_perceived": None,
        "k_true": None,
    }
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        result = perceive_views(frames, config, target_photo(shot.textures, truth.target, config))
        detections, error = result.detections, None
    except PerceptionError as exc:
        result, detections, error = None, getattr(exc, "detections", []), str(exc)
    # the views are perceived one frame at a time, then fused: the per-frame figure is the share;
    # the process's CPU time beside the wall time (which grows with whatever else shares the cores)
    time_s = (time.perf_counter() - t0) / len(frames)
    cpu_s = (time.process_time() - c0) / len(frames)
    body_to_id = {b: oid for oid, b in shot.bodies.items()}
    matches: dict[object, str] = {}  # detection (perceived id, or index without a scene) -> true id
    tp, center, yaw_box, yaw_cup, size, heights = 0, [], [], [], [], []
    shape_ok, cups, cups_as_cups, unmatched = 0, 0, 0, 0
    for k, det in enumerate(detections):
        seg = shot.segs[det.view]
        ids, counts = np.unique(seg[det.instance.pixels[:, 0], det.instance.pixels[:, 1]], return_counts=True)
        owner = body_to_id.get(int(ids[np.argmax(counts)]))
        if owner is None or owner in matches.values():
            # background, a second detection of one object (a stripe of it, a label): matches nothing
            unmatched += 1
            continue
        t = truth.get(owner)
        s = result.scene.get(det.object_id) if result is not None else _as_object(det)
        err = math.hypot(s.x - t.x, s.y - t.y)
        if err > bc.match_distance:
            unmatched += 1
            continue
        matches[det.object_id if result is not None else k] = owner
        tp += 1
        center.append(err * 1e3)
        shape_ok += s.shape == t.shape
        cups += t.shape == "cup"
        cups_as_cups += t.shape == "cup" and s.shape == "cup"
        heights.append(abs(_height(s) - _height(t)) * 1e3)
        gap = yaw_error("box", s.yaw, t.yaw) if s.shape == "box" and t.shape == "box" else None
        if gap is not None:
            # a box's yaw is defined modulo 90° once the sides are allowed to swap
            yaw_box.append(min(gap, abs(90.0 - gap)))
        if s.shape == "cup" and t.shape == "cup":
            # the handle's direction: what a cup's grasp directions and its handle's corridor turn on
            yaw_cup.append(yaw_error("cup", s.yaw, t.yaw))
        size += [e * 1e3 for e in _size_error(t, s, math.degrees((s.yaw - t.yaw) % math.pi))]
    found = len([o for o in matches.values() if o in seen_ids])
    row.update(
        {
            "detections": len(detections),
            "true_positives": tp,
            "found": found,
            "center_errors_mm": center,
            "box_yaw_errors_deg": yaw_box,
            "cup_yaw_errors_deg": yaw_cup,
            "size_errors_mm": size,
            "height_errors_mm": heights,
            "shape_correct": shape_ok,
            "unmatched": unmatched,
            "cups": cups,
            "cups_as_cups": cups_as_cups,
            "time_s": time_s,
            "cpu_s": cpu_s,
            "error": error,
        }
    )
    if result is None:
        row.update({"target_identified": False, "plan_valid": False, "same_k": False})
        return row, None
    target_ok = matches.get(result.scene.target) == truth.target
    # the plan on what was perceived, with the clearance margin `robust` buys, judged on what
    # is there
    plan, _ = plan_with_margin(result.scene, config)
    true_plan = plan_scene(truth, "optimal", config, reference=False)
    valid = False
    if plan.valid and target_ok and all(p in matches for p in plan.sequence):
        model = GraspModel(truth, config)
        seq = [truth.index(matches[p]) for p in plan.sequence]
        valid = model.check_plan(seq) is None
    row.update(
        {
            "target_identified": target_ok,
            "plan_valid": valid,
            "same_k": valid and len(plan.sequence) == len(true_plan.sequence),
            "k_perceived": plan.removed if plan.valid else None,
            "k_true": true_plan.removed if true_plan.valid else None,
        }
    )
    return row, result


def _height(obj) -> float:
    return float(obj.size[2]) if obj.shape == "box" else float(obj.height)


def _as_object(det):
    """A detection's fitted centre, for matching when no scene could be built (no target seen)."""
    from types import SimpleNamespace

    return SimpleNamespace(
        x=det.fit.x,
        y=det.fit.y,
        yaw=det.fit.yaw,
        shape=det.fit.shape,
        size=det.fit.size,
        radius=det.fit.radius,
        height=det.fit.height,
    )


@dataclass
class PerceptionBench:
    rows: list[dict]
    summary: list[dict]
    settings: dict


def _with_detector(config: Config, detector: str) -> Config:
    return config.model_copy(update={"perception": config.perception.model_copy(update={"detector": detector})})


def run(
    ns: list[int],
    instances: int,
    seed: int,
    config: Config,
    workers: int,
    fmt_bag: str = "ros2",
    progress: bool = True,
    detectors: list[str] | None = None,
) -> PerceptionBench:
    """Every detector (default: the configured one) on the same scenes, recorded the same way."""
    detectors = detectors or [config.perception.detector]
    jobs = [(n, i, scene_seed(seed, n, i), config, fmt_bag, detectors) for n in ns for i in range(instances)]
    t0 = time.perf_counter()
    with process_pool(workers) as pool:
        rows = [
            row
            for scene_rows in tqdm(
                pool.map(_evaluate, jobs), total=len(jobs), desc="bench perception", unit="scene", disable=not progress
            )
            for row in scene_rows
        ]
    summary = []
    height_off_mm = config.bench.perception.height_off * 1e3
    for d, n in ((d, n) for d in detectors for n in ns):
        sel = [r for r in rows if r["n"] == n and r["detector"] == d]
        vis = sum(r["visible_objects"] for r in sel)
        det = sum(r["detections"] for r in sel)
        centers = [e for r in sel for e in r["center_errors_mm"]]
        yaws = [e for r in sel for e in r["box_yaw_errors_deg"]]
        cup_yaws = [e for r in sel for e in r.get("cup_yaw_errors_deg", [])]
        sizes = [e for r in sel for e in r["size_errors_mm"]]
        tv = [r for r in sel if r["target_visible"]]
        tps = sum(r["true_positives"] for r in sel)
        times = [r["time_s"] for r in sel if r["time_s"] is not None]
        cpus = [r["cpu_s"] for r in sel if r.get("cpu_s") is not None]
        summary.append(
            {
                "detector": d,
                "n": n,
                "scenes": len(sel),
                "recall": sum(r["found"] for r in sel) / vis if vis else None,
                "precision": sum(r["true_positives"] for r in sel) / det if det else None,
                "target_identified": sum(r["target_identified"] for r in tv) / len(tv) if tv else None,
                "center_median_mm": quantile(centers, 0.5),
                "center_p95_mm": quantile(centers, 0.95),
                "box_yaw_median_deg": quantile(yaws, 0.5),
                "cup_yaw_median_deg": quantile(cup_yaws, 0.5),
                "cup_yaw_p95_deg": quantile(cup_yaws, 0.95),
                "cup_yaws_off": sum(e > config.bench.perception.cup_yaw_off for e in cup_yaws),
                "size_median_mm": quantile(sizes, 0.5),
                "shape_correct": sum(r["shape_correct"] for r in sel) / tps if tps else None,
                "heights_off": sum(e > height_off_mm for r in sel for e in r["height_errors_mm"]),
                "matched": tps,
                "unmatched": sum(r["unmatched"] for r in sel),
                "cups": sum(r["cups"] for r in sel),
                "cups_as_cups": sum(r["cups_as_cups"] for r in sel),
                "plan_valid": sum(r["plan_valid"] for r in sel) / len(sel) if sel else None,
                "plan_valid_target_visible": sum(r["plan_valid"] for r in tv) / len(tv) if tv else None,
                "same_k": sum(r["same_k"] for r in sel) / len(sel) if sel else None,
                "time_median_s": quantile(times, 0.5),
                "time_p95_s": quantile(times, 0.95),
                "cpu_median_s": quantile(cpus, 0.5),
                "cpu_p95_s": quantile(cpus, 0.95),
                "errors": [r["error"] for r in sel if r.get("error")],
            }
        )
    settings = {
        "n": ns,
        "instances": instances,
        "seed": seed,
        "workers": workers,
        "format": fmt_bag,
        "detectors": detectors,
        "appearance": config.sim.appearance.mode,
        "textures": config.sim.appearance.textures,
        "lighting": "random" if config.sim.appearance.lighting.random else "fixed",
        "cameras": config.bench.perception.cameras,
        "detector": config.perception.detector,
        "wall_s": time.perf_counter() - t0,
    }
    return PerceptionBench(rows, summary, settings)


def table(b: PerceptionBench) -> str:
    header = [
        "detector",
        "N",
        "recall",
        "precision",
        "target identified",
        "centre error median / p95",
        "box yaw median",
        "cup yaw median / p95",
        "cup yaws off",
        "size error median",
        "shape correct",
        "heights off",
        "cups as cups",
        "matching nothing",
        "plan valid on truth (target visible)",
        "same K",
        "time per frame median / p95",
        "CPU per frame median / p95",
    ]
    rows = [
        [
            str(s.get("detector", "geometric")),
            str(s["n"]),
            fmt(s["recall"], 1, 100, "%"),
            fmt(s["precision"], 1, 100, "%"),
            fmt(s["target_identified"], 0, 100, "%"),
            f"{fmt(s['center_median_mm'], 1, 1, ' mm')} / {fmt(s['center_p95_mm'], 1, 1, ' mm')}",
            fmt(s["box_yaw_median_deg"], 1, 1, "°"),
            f"{fmt(s.get('cup_yaw_median_deg'), 1, 1, '°')} / {fmt(s.get('cup_yaw_p95_deg'), 1, 1, '°')}",
            f"{s.get('cup_yaws_off', 0)} of {s.get('cups_as_cups', 0)}",
            fmt(s["size_median_mm"], 1, 1, " mm"),
            fmt(s.get("shape_correct"), 0, 100, "%"),
            f"{s.get('heights_off', 0)} of {s.get('matched', 0)}",
            f"{s.get('cups_as_cups', 0)} / {s.get('cups', 0)}",
            str(s.get("unmatched", 0)),
            f"{fmt(s['plan_valid'], 0, 100, '%')} ({fmt(s['plan_valid_target_visible'], 0, 100, '%')})",
            fmt(s["same_k"], 0, 100, "%"),
            f"{fmt(s['time_median_s'], 0, 1e3, ' ms')} / {fmt(s['time_p95_s'], 0, 1e3, ' ms')}",
            f"{fmt(s.get('cpu_median_s'), 0, 1e3, ' ms')} / {fmt(s.get('cpu_p95_s'), 0, 1e3, ' ms')}",
        ]
        for s in b.summary
    ]
    return markdown_table(header, rows)


def write(b: PerceptionBench, out: Path) -> list[Path]:
    paths = write_results(out, b.settings, b.summary, b.rows, table(b))
    extra = [out / "detection_vs_n.png", out / "center_error_vs_n.png", out / "time_vs_n.png"]
    detectors = list(dict.fromkeys(s.get("detector", "geometric") for s in b.summary))

    def series(keys: tuple[str, ...]) -> tuple[list[dict], list[str]]:
        # one line per detector and figure: "hybrid recall", or just "recall" with one detector
        def name(d: str, k: str) -> str:
            return k if len(detectors) == 1 else f"{d} {k}"

        rows = [dict(s, algorithm=name(s.get("detector", "geometric"), k), value=s[k]) for s in b.summary for k in keys]
        return rows, [name(d, k) for d in detectors for k in keys]

    rows, names = series(("recall", "precision", "plan_valid"))
    plot_vs_n(rows, names, "value", "rate [%]", extra[0], scale=100)
    rows, names = series(("center_median_mm", "center_p95_mm"))
    plot_vs_n(rows, names, "value", "centre error [mm]", extra[1])
    rows, names = series(("time_median_s",))
    plot_vs_n(rows, names, "value", "median time per frame [s]", extra[2])
    return paths + extra
