"""The detector registry: how one frame becomes object instances with a shape each.

`geometric` cuts the cloud at depth and colour jumps and fits every part (segment.py,
classify.py); `learned` takes the network's instances, classes and amodal boxes as they are
(detector_infer.py); `hybrid` takes the network's instances and class and refits each with the
geometric fits. The names are the CLI's `--detector` choices and what `perception.detector`
accepts. Kept free of torch and open3d: the config validator and the CLI read this list.
"""

from __future__ import annotations

__all__ = ["DETECTORS", "DETECTOR_SUMMARIES"]

DETECTOR_SUMMARIES: dict[str, str] = {
    "geometric": "depth and colour segmentation, shapes fitted to the points",
    "learned": "the network's instances, classes and amodal oriented boxes",
    "hybrid": "the network's instances and class, shapes refitted geometrically",
}
DETECTORS: tuple[str, ...] = tuple(DETECTOR_SUMMARIES)
