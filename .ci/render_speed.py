"""Render time per 640 x 480 frame, flat against printed objects: a measurement, not a test.

    .venv/bin/python .ci/render_speed.py [--n 8] [--scenes 5] [--repeats 5]

Builds generated scenes (as `bench perception` does) once per appearance and times the fixed
tripod's render (`execution.camera.render`, depth degradation included), printing the median.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from shelfpick.bench.planners import scene_seed
from shelfpick.config import load_config
from shelfpick.datasets.generator import generate_scene
from shelfpick.execution import camera as cam
from shelfpick.execution.appearance import with_appearance
from shelfpick.execution.world import SimWorld


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=8)
    ap.add_argument("--scenes", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    base = load_config()
    looks = {
        "flat": base,
        "printed": with_appearance(base, mode="printed"),
        "printed, random light": with_appearance(base, mode="printed", lighting="random"),
    }
    pose = cam.tripod_pose(base.camera.fixed)
    times: dict[str, list[float]] = {name: [] for name in looks}
    builds: dict[str, list[float]] = {name: [] for name in looks}
    for i in range(args.scenes):
        seed = scene_seed(base.bench.seed, args.n, i)
        scene = generate_scene(args.n, seed, base)
        worlds = {}
        try:
            for name, config in looks.items():
                t0 = time.perf_counter()
                worlds[name] = SimWorld(scene, config, appearance_seed=seed)
                builds[name].append(time.perf_counter() - t0)
                worlds[name].set_arm(config.camera.fixed.arm_park)
            rng = np.random.default_rng(seed)
            # the looks interleaved, so that a busy machine slows them alike
            for _ in range(args.repeats):
                for name, config in looks.items():
                    t0 = time.perf_counter()
                    cam.render(
                        worlds[name].client, pose, config.camera, rng, 0, "fixed", config.sim.appearance.lighting
                    )
                    times[name].append(time.perf_counter() - t0)
        finally:
            for w in worlds.values():
                w.close()
    flat = statistics.median(times["flat"])
    for name in looks:
        t = times[name]
        print(
            f"{name:>22}: render median {statistics.median(t) * 1e3:6.1f} ms ({statistics.median(t) / flat:.2f} x flat; "
            f"min {min(t) * 1e3:.1f}, {len(t)} frames); world build median {statistics.median(builds[name]) * 1e3:.0f} ms"
        )


if __name__ == "__main__":
    main()
