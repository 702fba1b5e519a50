"""Physical constants and unit helpers (SI units throughout).

Values are those of the paper's code (`amazzoli/Kite_power`, ``lib/utils.h``), see
``docs/physics.md`` and the model spec section 1.1. Degrees appear only at the edges of the
package (configuration, plots) and in names ending in ``_deg``.
"""

from __future__ import annotations

import math

#: Standard gravity used by the paper's code [m s^-2] (KP lib/utils.h; Orzan's code uses 9.81).
GRAVITY: float = 9.806
#: Air density [kg m^-3] (KP lib/utils.h).
AIR_DENSITY: float = 1.225
#: One degree in radians [rad].
DEG: float = math.pi / 180.0


def deg2rad(value_deg: float) -> float:
    """Convert degrees to radians."""
    return value_deg * DEG


def rad2deg(value_rad: float) -> float:
    """Convert radians to degrees."""
    return value_rad / DEG
