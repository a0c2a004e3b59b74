"""The recording beside its digital twin: recorded colour | the twin's colour | depth difference.

The heat map is the twin's depth minus the recorded depth on the pixels compared (the shelf,
both with a reading), blue where the twin is nearer, red where it is farther, on a fixed scale
(`sim.twin.heat_max_mm`) so that pictures of different runs read alike; grey was not compared.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from shelfpick.frame import Frame  # noqa: E402


def draw_twin(
    recorded: Frame, twin: Frame, diff_mm: np.ndarray, median_mm: float | None, scale_mm: float, path
) -> Path:
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    axes[0].imshow(recorded.rgb)
    axes[0].set_title("recorded colour")
    axes[1].imshow(twin.rgb)
    axes[1].set_title("the twin, same pose and intrinsics")
    cmap = plt.get_cmap("RdBu_r").with_extremes(bad="#bbbbbb")
    im = axes[2].imshow(np.ma.masked_invalid(diff_mm), cmap=cmap, vmin=-scale_mm, vmax=scale_mm)
    shown = "–" if median_mm is None else f"{median_mm:.1f} mm"
    axes[2].set_title(f"twin − recorded depth (median |diff| {shown})")
    fig.colorbar(im, ax=axes[2], fraction=0.035, pad=0.02, label="mm")
    for ax in axes:
        ax.set_axis_off()
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return Path(path)
