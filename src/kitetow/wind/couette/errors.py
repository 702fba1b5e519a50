"""The errors of the Couette generator (each message names the time and the parameters)."""

from __future__ import annotations


class CouetteError(RuntimeError):
    """The Couette generation failed (the message names the time and the parameters)."""


class CouetteBlowupError(CouetteError):
    """The solution became NaN/infinite or ran away."""


class CouetteSpinupError(CouetteError):
    """The flow relaminarised or did not become statistically steady within ``max_spinup``."""
