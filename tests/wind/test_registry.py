"""The wind registry: one entry per kind of the configuration, with what its sources say."""

from __future__ import annotations

import numpy as np

from kitetow.config import Config
from kitetow.config._registry import WIND_KINDS
from kitetow.physics.batch import BATCH_FUSED, BATCH_PREFETCHED, BATCH_STAGED, batch_wind
from kitetow.wind import REGISTRY, VECTORISABLE_KINDS, make_wind
from kitetow.wind.gridded import GriddedWind

_HOOKS = {"fused": BATCH_FUSED, "staged": BATCH_STAGED, "prefetched": BATCH_PREFETCHED}


def test_every_configured_kind_is_registered() -> None:
    assert set(REGISTRY) == set(WIND_KINDS)
    assert set(VECTORISABLE_KINDS) == {k for k, e in REGISTRY.items() if e.batch_mode == "fused"}


def test_batch_mode_is_what_the_sources_say() -> None:
    """The registry's batch mode equals the hooks the physics picks for a built source."""
    for kind in ("constant", "linear", "log", "lognoise"):
        cfg = Config.model_validate({"wind": {"kind": kind}}).wind
        bw = batch_wind(True, make_wind(cfg))
        assert bw is not None
        assert bw[0] == _HOOKS[REGISTRY[kind].batch_mode], kind
    frames = np.zeros((2, 3, 4, 4, 3), dtype=np.float32)
    src = GriddedWind(frames, np.linspace(0.0, 60.0, 3), x0=0.0, dx=10.0, y0=0.0, dy=10.0,
                      dt_frame=1.0)  # fmt: skip
    bw = batch_wind(True, src)
    assert bw is not None
    assert bw[0] == _HOOKS[REGISTRY["gridded"].batch_mode]
    assert REGISTRY["synthetic"].batch_mode == "staged"
