"""The light a frame is shaded with: PyBullet's fixed light, or one drawn per frame.

With `lighting.random` off nothing is passed to the renderer, so frames are exactly those of a
world without the lighting section (and no draw is taken from the camera's generator). On, each
frame draws a direction within `direction_jitter_deg` of `direction`, a light colour a little off
white, and ambient, diffuse and specular coefficients from their spans.
"""

from __future__ import annotations

import math

import numpy as np

from shelfpick.config import LightingConfig


def _jittered(direction, max_deg: float, rng: np.random.Generator) -> np.ndarray:
    """A unit vector within `max_deg` of `direction`, uniform over that cap of the sphere."""
    d = np.asarray(direction, dtype=float)
    d /= np.linalg.norm(d)
    cos_max = math.cos(math.radians(max_deg))
    cos_t = rng.uniform(cos_max, 1.0)
    phi = rng.uniform(0.0, 2 * math.pi)
    helper = np.eye(3)[int(np.argmin(np.abs(d)))]  # the axis least along d: never parallel to it
    e1 = np.cross(d, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    sin_t = math.sqrt(max(0.0, 1.0 - cos_t * cos_t))
    return cos_t * d + sin_t * (math.cos(phi) * e1 + math.sin(phi) * e2)


def light_args(lighting: LightingConfig | None, rng: np.random.Generator) -> dict[str, object]:
    """Keyword arguments for pybullet.getCameraImage: none for the fixed light."""
    if lighting is None or not lighting.random:
        return {}
    direction = _jittered(lighting.direction, lighting.direction_jitter_deg, rng)
    colour = 1.0 - rng.uniform(0.0, lighting.colour_jitter, 3)
    return {
        "lightDirection": [float(v) for v in direction],
        "lightColor": [float(v) for v in colour],
        "lightAmbientCoeff": float(rng.uniform(lighting.ambient.lo, lighting.ambient.hi)),
        "lightDiffuseCoeff": float(rng.uniform(lighting.diffuse.lo, lighting.diffuse.hi)),
        "lightSpecularCoeff": float(rng.uniform(lighting.specular.lo, lighting.specular.hi)),
    }
