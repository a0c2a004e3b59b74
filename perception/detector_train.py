"""Training the learned detector on a generated dataset (datasets/detector_data.py), and the
validation figures its model card reports.

Frames are split by scene (both tripods' views of a scene fall on one side), so validation
never sees a layout it trained on from the other corner. Augmentation: the shelf mirrored
about x = 0 (the two tripods are each other's mirror image, so a mirrored frame is a frame the
other tripod could take, with x, the x votes and the yaws mirrored), and the colour channels
permuted with a random gain (the class must come from shape, not from the palette).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from shelfpick.config import Config
from shelfpick.errors import InputError

__all__ = ["TrainResult", "frame_targets", "train_detector", "validate", "validation_table"]

CLASS_INDEX = {"box": 0, "cylinder": 1, "cup": 2}


@dataclass
class TrainResult:
    epochs: int
    train_frames: int
    val_frames: int
    wall_s: float
    losses: list[dict[str, float]]
    validation: dict[str, Any]
    meta: dict[str, Any] = field(default_factory=dict)


def _canonical_box(size, yaw: float) -> tuple[float, float, float, float]:
    """a >= b, the yaw along a (a box is the same box turned a quarter with its sides swapped)."""
    a, b, h = size
    if a < b:
        a, b, yaw = b, a, yaw + 0.5 * math.pi
    return a, b, h, yaw


def frame_targets(instances: np.ndarray, labels: dict, xyz: np.ndarray, rows, cols, config: Config) -> np.ndarray:
    """Per grid pixel the training targets (T×h×w float32): object (0/1), class index, vote
    valid (object pixel with depth), dx, dy, cos 2θ, sin 2θ, cos θ, sin θ, a, b, h, box, cup."""
    t = config.detector.targets
    inst = instances[rows[:, None], cols[None, :]]
    h, w = inst.shape
    out = np.zeros((14, h, w), np.float32)
    valid = np.isfinite(xyz[..., 2])
    for obj in labels["objects"]:
        m = inst == obj["index"]
        if not m.any():
            continue
        cls = CLASS_INDEX[obj["shape"]]
        if obj["shape"] == "box":
            a, b, hh, yaw = _canonical_box(obj["size"], obj["yaw"])
        else:
            a = b = 2.0 * obj["radius"]
            hh, yaw = obj["height"], obj["yaw"]
        out[0][m] = 1.0
        out[1][m] = cls
        vm = m & valid
        out[2][vm] = 1.0
        out[3][vm] = (obj["x"] - xyz[..., 0][vm]) / t.offset_scale
        out[4][vm] = (obj["y"] - xyz[..., 1][vm]) / t.offset_scale
        out[5][m], out[6][m] = math.cos(2 * yaw), math.sin(2 * yaw)
        out[7][m], out[8][m] = math.cos(yaw), math.sin(yaw)
        out[9][m], out[10][m], out[11][m] = a / t.size_scale, b / t.size_scale, hh / t.size_scale
        out[12][m] = cls == 0
        out[13][m] = cls == 2
    return out


def _load(files: list[Path], config: Config, progress) -> tuple[np.ndarray, np.ndarray, list[tuple[str, int]]]:
    from shelfpick.datasets.detector_data import read_frame
    from shelfpick.perception.detector_input import network_input

    xs, ys, scenes = [], [], []
    for f in files:
        lf = read_frame(f)
        inp = network_input(lf.frame(), config)
        xs.append(inp.image)
        ys.append(frame_targets(lf.instances, lf.labels, inp.xyz, inp.rows, inp.cols, config))
        scenes.append((str(f.parent), int(lf.labels["scene_index"])))
        if progress is not None:
            progress(1)
    return np.stack(xs), np.stack(ys), scenes


def _augment(x, y, rng: np.random.Generator, tc):
    """A random crop of the grid (the same for the batch: the network is convolutional, and a
    smaller grid is a cheaper step), mirrored about x = 0 for half the batch, the colours of
    every frame permuted and scaled."""
    import torch

    h, w = min(tc.crop[0], x.shape[-2]), min(tc.crop[1], x.shape[-1])
    r0 = int(rng.integers(0, x.shape[-2] - h + 1))
    c0 = int(rng.integers(0, x.shape[-1] - w + 1))
    x, y = x[..., r0 : r0 + h, c0 : c0 + w].clone(), y[..., r0 : r0 + h, c0 : c0 + w].clone()
    flip = torch.from_numpy(rng.random(len(x)) < tc.mirror_fraction)
    if flip.any():
        xf, yf = x[flip].flip(-1), y[flip].flip(-1)
        xf[:, 4] = -xf[:, 4]  # world x (centred on the shelf's middle, x = 0)
        yf[:, 3] = -yf[:, 3]  # dx
        yf[:, 6] = -yf[:, 6]  # sin 2θ: θ -> π - θ
        yf[:, 7] = -yf[:, 7]  # cos θ
        x[flip], y[flip] = xf, yf
    for i in range(len(x)):
        perm = torch.from_numpy(rng.permutation(3))
        gain = torch.from_numpy(rng.uniform(tc.colour_gain.lo, tc.colour_gain.hi, 3).astype(np.float32))[:, None, None]
        x[i, 0:3] = (x[i, 0:3][perm] * gain).clamp(0.0, 1.0)
    return x, y


def _loss(out, y, tc) -> tuple[Any, dict[str, float]]:
    import torch
    from torch.nn import functional as F

    obj, vote, box, cup = y[:, 0], y[:, 2], y[:, 12], y[:, 13]

    def masked(err, m):
        return (err * m).sum() / m.sum().clamp(min=1.0)

    parts = {
        "foreground": F.binary_cross_entropy_with_logits(out[:, 0], obj),
        "class": masked(F.cross_entropy(out[:, 1:4], y[:, 1].long(), reduction="none"), obj),
        "offset": masked(F.smooth_l1_loss(out[:, 4:6], y[:, 3:5], reduction="none", beta=0.05).sum(1), vote),
        "yaw": masked((out[:, 6:8] - y[:, 5:7]).abs().sum(1), box)
        + masked((out[:, 8:10] - y[:, 7:9]).abs().sum(1), cup),
        "size": masked(F.smooth_l1_loss(out[:, 10:13], y[:, 9:12], reduction="none", beta=0.05).sum(1), obj),
    }
    weights = {
        "foreground": tc.loss_foreground,
        "class": tc.loss_class,
        "offset": tc.loss_offset,
        "yaw": tc.loss_yaw,
        "size": tc.loss_size,
    }
    total = torch.stack([weights[k] * v for k, v in parts.items()]).sum()
    return total, {k: float(v.detach()) for k, v in parts.items()}


def _split(scenes: list[tuple[str, int]], fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Train and validation frame indices, whole scenes (dataset folder, scene index) to a side."""
    unique = sorted(set(scenes))
    rng = np.random.default_rng([seed, 0x5B1])
    n_val = int(round(fraction * len(unique)))
    if fraction > 0 and len(unique) > 1:
        n_val = max(1, n_val)
    val_scenes = {unique[i] for i in rng.permutation(len(unique))[:n_val]}
    is_val = np.array([s in val_scenes for s in scenes])
    return np.nonzero(~is_val)[0], np.nonzero(is_val)[0]


def train_detector(
    data: str | Path | list[str | Path],
    config: Config,
    epochs: int,
    seed: int,
    time_limit_s: float | None = None,
    progress: Callable[[str, int, int], Any] | None = None,
):
    """(network, arch, settings, TrainResult): trained on the dataset folder(s) `data`.

    `progress(stage, done, total)` is told of each loaded frame and each batch."""
    import torch

    from shelfpick.datasets.detector_data import dataset_frames
    from shelfpick.perception.detector_input import INPUT_CHANNELS
    from shelfpick.perception.detector_net import DetectorNet

    d = config.detector
    tc = d.train
    folders = data if isinstance(data, list) else [data]
    files = [f for folder in folders for f in dataset_frames(folder)]
    t0 = time.perf_counter()
    torch.manual_seed(seed)
    torch.set_num_threads(tc.threads)
    rng = np.random.default_rng([seed, 0x7EA1])
    n_loaded = [0]

    def loaded(k: int) -> None:
        n_loaded[0] += k
        if progress is not None:
            progress("load", n_loaded[0], len(files))

    x_all, y_all, scenes = _load(files, config, loaded)
    train_idx, val_idx = _split(scenes, tc.val_fraction, seed)
    if len(train_idx) == 0:
        raise InputError("too few scenes to keep any for training after the validation split", str(folders[0]))
    x, y = torch.from_numpy(x_all), torch.from_numpy(y_all)
    arch = {"in_channels": INPUT_CHANNELS, "width": d.net.width, "levels": d.net.levels}
    net = DetectorNet(**arch)
    opt = torch.optim.AdamW(net.parameters(), lr=tc.lr, weight_decay=tc.weight_decay)
    steps_per_epoch = math.ceil(len(train_idx) / tc.batch)
    total_steps = epochs * steps_per_epoch
    losses = []
    done_epochs, step = 0, 0
    stopped = False
    t_train = time.perf_counter()

    def progress_share() -> float:
        """How far training is: by steps, or by the time limit when that comes first (so the
        learning rate anneals by the deadline, not at an epoch the deadline cuts off)."""
        share = step / total_steps
        if time_limit_s is not None:
            share = max(share, (time.perf_counter() - t_train) / max(time_limit_s - (t_train - t0), 1e-9))
        return min(share, 1.0)

    for epoch in range(epochs):
        net.train()
        order = rng.permutation(train_idx)
        sums: dict[str, float] = {}
        batches = 0
        for b in range(steps_per_epoch):
            share = progress_share()
            if share >= 1.0 and step > 0:
                stopped = True
                break
            # linear warm-up, then cosine annealing to zero
            warm = tc.warmup_fraction
            factor = share / warm if share < warm else 0.5 * (1 + math.cos(math.pi * (share - warm) / (1 - warm)))
            for group in opt.param_groups:
                group["lr"] = tc.lr * max(factor, 0.01)
            idx = torch.from_numpy(order[b * tc.batch : (b + 1) * tc.batch])
            xb, yb = _augment(x[idx], y[idx], rng, tc)
            total, parts = _loss(net(xb), yb, tc)
            opt.zero_grad()
            total.backward()
            opt.step()
            step += 1
            batches += 1
            for k, v in parts.items():
                sums[k] = sums.get(k, 0.0) + v
            if progress is not None:
                progress(f"epoch {epoch + 1}/{epochs}", b + 1, steps_per_epoch)
        if batches == 0:
            break
        done_epochs = epoch + 1
        row = {"epoch": float(done_epochs), **{f"train_{k}": v / batches for k, v in sums.items()}}
        if len(val_idx):
            net.eval()
            with torch.inference_mode():
                vsum: dict[str, float] = {}
                for b in range(0, len(val_idx), tc.batch):
                    idx = torch.from_numpy(val_idx[b : b + tc.batch])
                    _, parts = _loss(net(x[idx]), y[idx], tc)
                    for k, v in parts.items():
                        vsum[k] = vsum.get(k, 0.0) + v * len(idx) / len(val_idx)
            row.update({f"val_{k}": v for k, v in vsum.items()})
        losses.append(row)
        if stopped:
            break
    net.eval()
    settings = {"input": d.input.model_dump(), "targets": d.targets.model_dump()}
    val_files = [files[i] for i in val_idx]
    validation = validate(net, settings, val_files, config, progress) if val_files else {}
    result = TrainResult(done_epochs, len(train_idx), len(val_idx), time.perf_counter() - t0, losses, validation)
    result.meta = {
        "data": [str(f) for f in folders],
        "frames": len(files),
        "train_frames": len(train_idx),
        "val_frames": len(val_idx),
        "epochs": done_epochs,
        "epochs_asked": epochs,
        "seed": seed,
        "wall_s": round(result.wall_s, 1),
        "threads": tc.threads,
        "steps": step,
        "stopped_by_time_limit": stopped,
        "validation": validation,
        "train": tc.model_dump(),
        "net": d.net.model_dump(),
    }
    return net, arch, settings, result


def _size_errors(pred, truth: dict) -> list[float]:
    a, b, h = pred.size
    if truth["shape"] == "box" and pred.shape == "box":
        ta, tb, th, tyaw = _canonical_box(truth["size"], truth["yaw"])
        pa, pb, ph, pyaw = _canonical_box((a, b, h), pred.yaw)
        return [abs(pa - ta), abs(pb - tb), abs(ph - th)]
    if truth["shape"] != "box" and pred.shape != "box":
        return [abs(0.25 * (a + b) - truth["radius"]), abs(h - truth["height"])]
    return []


def validate(net, settings: dict, files: list[Path], config: Config, progress=None) -> dict[str, Any]:
    """Instances decoded on the validation frames against their labels: per-class precision
    and recall, centre and size errors (median, mm), the share of shapes right."""
    import torch

    from shelfpick.datasets.detector_data import read_frame
    from shelfpick.perception.detector_infer import decode
    from shelfpick.perception.detector_input import filtered_depth, network_input

    v = config.detector.validation
    d = config.detector
    from shelfpick.config import DetectorInput, DetectorTargets

    cfg = config.model_copy(
        update={
            "detector": d.model_copy(
                update={
                    "input": DetectorInput(**settings["input"]),
                    "targets": DetectorTargets(**settings["targets"]),
                }
            )
        }
    )
    stats = {c: {"tp_pred": 0, "pred": 0, "found": 0, "truth": 0} for c in CLASS_INDEX}
    centre, size, shape_right, matched = [], [], 0, 0
    for i, f in enumerate(files):
        lf = read_frame(f)
        frame = lf.frame()
        depth = filtered_depth(frame, cfg.perception.cloud.median_px)
        inp = network_input(frame, cfg, depth)
        with torch.inference_mode():
            out = net(torch.from_numpy(inp.image)[None])[0].numpy()
        preds = decode(frame, cfg, inp, out, depth)
        truth = lf.labels["objects"]
        used: set[int] = set()
        owner: dict[int, int] = {}
        for k, p in sorted(enumerate(preds), key=lambda kp: -kp[1].pixels.shape[0]):
            best, best_d = None, v.match_distance
            for t in truth:
                dist = math.hypot(p.x - t["x"], p.y - t["y"])
                if t["index"] not in used and dist < best_d:
                    best, best_d = t, dist
            stats[p.shape]["pred"] += 1
            if best is None:
                continue
            used.add(best["index"])
            owner[best["index"]] = k
            matched += 1
            centre.append(best_d * 1e3)
            size += [e * 1e3 for e in _size_errors(p, best)]
            shape_right += p.shape == best["shape"]
            stats[p.shape]["tp_pred"] += p.shape == best["shape"]
        for t in truth:
            if t["visible_fraction"] < v.min_visible:
                continue
            stats[t["shape"]]["truth"] += 1
            hit = owner.get(t["index"])
            stats[t["shape"]]["found"] += hit is not None and preds[hit].shape == t["shape"]
        if progress is not None:
            progress("validate", i + 1, len(files))
    per_class = {
        c: {
            "precision": s["tp_pred"] / s["pred"] if s["pred"] else None,
            "recall": s["found"] / s["truth"] if s["truth"] else None,
            "predicted": s["pred"],
            "true": s["truth"],
        }
        for c, s in stats.items()
    }
    pred_total = sum(s["pred"] for s in stats.values())
    truth_total = sum(s["truth"] for s in stats.values())
    return {
        "frames": len(files),
        "per_class": per_class,
        "precision_any_class": matched / pred_total if pred_total else None,
        "recall": sum(s["found"] for s in stats.values()) / truth_total if truth_total else None,
        "shape_right": shape_right / matched if matched else None,
        "centre_median_mm": float(np.median(centre)) if centre else None,
        "centre_p95_mm": float(np.percentile(centre, 95)) if centre else None,
        "size_median_mm": float(np.median(size)) if size else None,
    }


def _pct(v) -> str:
    return "–" if v is None else f"{100 * v:.1f} %"


def _mm(v) -> str:
    return "–" if v is None else f"{v:.1f} mm"


def validation_table(val: dict[str, Any]) -> str:
    """The validation figures as a markdown table (per class, then overall)."""
    if not val:
        return "(no validation frames: data.val_fraction is 0 or there is one scene)"
    lines = ["| class | precision | recall | predicted | true (≥ min visible) |", "|---|---|---|---|---|"]
    for c, s in val["per_class"].items():
        lines.append(f"| {c} | {_pct(s['precision'])} | {_pct(s['recall'])} | {s['predicted']} | {s['true']} |")
    lines.append("")
    lines.append(
        f"frames {val['frames']}; recall {_pct(val['recall'])}, precision (any class) "
        f"{_pct(val['precision_any_class'])}, shape right {_pct(val['shape_right'])}; centre error median "
        f"{_mm(val['centre_median_mm'])} (p95 {_mm(val['centre_p95_mm'])}), size error median {_mm(val['size_median_mm'])}"
    )
    return "\n".join(lines)
