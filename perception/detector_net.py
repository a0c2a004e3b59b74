"""The learned detector's network and its weights file (docs/detector.md).

A small encoder-decoder (a U-Net of `levels` levels) over the grid input of detector_input:
per grid pixel, whether it shows an object, the object's class, and dense votes for the
object's amodal box in the board's frame (the centre as an offset from the pixel's world
point, the yaw as cos 2θ / sin 2θ for boxes and cos θ / sin θ for cups, the size). Instances
are the clusters of the centre votes (detector_infer): votes of one object land together
wherever its colours change, which a segmentation cut at colour borders cannot do.

The weights file carries the architecture and the input and target scalings it was trained
with, so a file stays usable whatever configs/detector.yaml says later.
"""

from __future__ import annotations

import functools
from importlib import resources
from pathlib import Path
from typing import Any

import torch
from torch import nn
from torch.nn import functional as F

from shelfpick.errors import InputError

__all__ = [
    "CLASSES",
    "OUTPUT_CHANNELS",
    "WEIGHTS_FORMAT",
    "DetectorNet",
    "LoadedDetector",
    "default_weights_path",
    "load_detector",
    "save_detector",
]

WEIGHTS_FORMAT = "shelfpick.detector-weights/1"
CLASSES = ("box", "cylinder", "cup")
# output channels: foreground logit, class logits, centre offset (dx, dy), cos 2θ, sin 2θ (boxes),
# cos θ, sin θ (cups: the handle's direction), size (a, b, h)
FG, CLS, OFF, YAW2, YAW1, SIZE = 0, slice(1, 4), slice(4, 6), slice(6, 8), slice(8, 10), slice(10, 13)
OUTPUT_CHANNELS = 13
SHIPPED = "detector.pt"


def _conv(cin: int, cout: int, stride: int = 1, dilation: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride=stride, padding=dilation, dilation=dilation, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


class DetectorNet(nn.Module):
    """U-Net on half the input grid: a strided stem (the input grid's detail is seen once, the
    work done at half its size), `levels` encoder levels each halving the resolution with
    twice the width (capped at 3× the first), a dilated layer at the bottom for the context of
    a whole object, a decoder of one layer per level joining each level's skip, and a 1×1 head
    upsampled to the input grid. Sized for ≤ 0.1 s per frame on one busy CPU core, with the
    cloud and decoding included (docs/detector.md)."""

    def __init__(self, in_channels: int, width: int, levels: int):
        super().__init__()
        chans = [min(width * 2**i, width * 3) for i in range(levels)]
        self.stem = nn.Sequential(_conv(in_channels, chans[0], stride=2), _conv(chans[0], chans[0]))
        self.down = nn.ModuleList(
            nn.Sequential(_conv(chans[i - 1], chans[i], stride=2), _conv(chans[i], chans[i])) for i in range(1, levels)
        )
        self.bottom = _conv(chans[-1], chans[-1], dilation=2)
        self.up = nn.ModuleList(_conv(chans[i] + chans[i - 1], chans[i - 1]) for i in range(levels - 1, 0, -1))
        self.head = nn.Conv2d(chans[0], OUTPUT_CHANNELS, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        skips = [self.stem(x)]
        for block in self.down:
            skips.append(block(skips[-1]))
        y = self.bottom(skips[-1])
        for block, skip in zip(self.up, reversed(skips[:-1])):
            y = F.interpolate(y, size=skip.shape[-2:], mode="nearest")
            y = block(torch.cat([y, skip], dim=1))
        return F.interpolate(self.head(y), size=x.shape[-2:], mode="bilinear", align_corners=False)


class LoadedDetector:
    """A network ready for inference, with the settings it was trained under."""

    def __init__(self, net: DetectorNet, settings: dict[str, Any], meta: dict[str, Any], path: str):
        self.net = net.eval()
        self.settings = settings  # {"input": ..., "targets": ...} as configs/detector.yaml spells them
        self.meta = meta
        self.path = path


def default_weights_path() -> Path:
    return Path(str(resources.files("shelfpick.perception").joinpath("weights", SHIPPED)))


def save_detector(
    net: DetectorNet, arch: dict[str, int], settings: dict[str, Any], meta: dict[str, Any], path: str | Path
) -> None:
    """Write the weights to `path` (the caller stages it: outputs.staged)."""
    state = {k: v.detach().clone() for k, v in net.state_dict().items()}
    torch.save({"format": WEIGHTS_FORMAT, "arch": arch, "settings": settings, "meta": meta, "state": state}, path)


@functools.lru_cache(maxsize=4)
def _load(path: str, mtime_ns: int) -> LoadedDetector:
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many kinds (pickle, zip, runtime) for a damaged file
        raise InputError(f"not a readable detector weights file ({type(exc).__name__}: {exc})", path) from None
    if not isinstance(blob, dict) or blob.get("format") != WEIGHTS_FORMAT:
        raise InputError(f"not a {WEIGHTS_FORMAT} file", path)
    try:
        arch = blob["arch"]
        net = DetectorNet(int(arch["in_channels"]), int(arch["width"]), int(arch["levels"]))
        net.load_state_dict(blob["state"])
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise InputError(f"weights do not fit the detector network ({exc})", path) from None
    return LoadedDetector(net, blob["settings"], blob.get("meta", {}), path)


def load_detector(path: str | Path | None) -> LoadedDetector:
    """The weights at `path` (None: the shipped ones), loaded once per process and file
    version; an InputError naming the file when it is missing or damaged."""
    p = default_weights_path() if path is None else Path(path)
    if not p.is_file():
        raise InputError(
            "no such detector weights file" + (" (shipped weights missing)" if path is None else ""), str(p)
        )
    return _load(str(p), p.stat().st_mtime_ns)
