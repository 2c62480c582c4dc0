"""The port–starboard mirror image of a window (`train.py --mirror`).

A hull whose shape and mass are symmetric about its centre plane (`seastate vessel check` says
whether a vessel's data are; its thrusters need not be, src/hydro/symmetry.rs) is mapped onto
itself by the reflection M = diag(1, -1, 1) of the body frame {b} (x to the bow, y to starboard, z down),
and M maps its motion in a sea from beta onto its motion in the same sea from -beta: the wave's
direction of travel (cos beta, sin beta) becomes (cos beta, -sin beta). Linear accelerations are
vectors, a' = M a, so only y changes sign; angular velocities and accelerations are
pseudovectors, w' = det(M) M w, so x and z change sign and y does not (Goldstein, Classical
Mechanics, ch. 4, improper rotations). The labels Hs and Tp do not change.

Every window of such a vessel thus gives a second, equally valid one: the training sees each sea
from both sides, which a campaign of a few thousand cases only samples once.
"""

from __future__ import annotations

import numpy as np

from .data import SECTORS, sector_of

# Sign of each dataset channel (docs/dataset.md) under the reflection y -> -y.
SIGNS = {
    "linear_x": 1.0, "linear_y": -1.0, "linear_z": 1.0,
    "angular_x": -1.0, "angular_y": 1.0, "angular_z": -1.0,
    "angular_velocity_x": -1.0, "angular_velocity_y": 1.0, "angular_velocity_z": -1.0,
}


def channel_signs(channels: list[str]) -> np.ndarray:
    """The factor of each channel under the mirror, [C] float32; a channel whose behaviour under
    the reflection is not known here is refused (ValueError naming it)."""
    unknown = [c for c in channels if c not in SIGNS]
    if unknown:
        raise ValueError(f"--mirror: no mirror rule for channel(s) {unknown}; it knows {sorted(SIGNS)}")
    return np.array([SIGNS[c] for c in channels], dtype=np.float32)


def mirrored_direction(direction_deg: np.ndarray) -> np.ndarray:
    """beta -> -beta, in [0, 360) degrees."""
    return np.mod(-np.asarray(direction_deg, dtype=np.float64), 360.0)


def mirrored_onehot(direction_deg: np.ndarray) -> np.ndarray:
    """One-hot sectors [rows, 12] of the mirrored directions, by the sector rule itself (a
    direction on a sector's edge does not mirror onto the mirrored sector's edge: the sectors
    are half-open)."""
    beta = mirrored_direction(direction_deg)
    out = np.zeros((beta.size, SECTORS), dtype=np.float32)
    out[np.arange(beta.size), [sector_of(b) - 1 for b in beta]] = 1.0
    return out
