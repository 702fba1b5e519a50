"""Shared fixtures and helpers: configurations, packed kernel arrays, reference formulae."""

from __future__ import annotations

import os
import sys
from typing import Any

import numpy as np
import pytest

from kitetow._rng import seed_states
from kitetow.config import Config, parse_config
from kitetow.physics import layout as L
from kitetow.physics import pack, reset_state, rollout_fixed
from kitetow.physics.integrators import get_integrator
from kitetow.wind import ConstantWind

os.environ.setdefault("MPLBACKEND", "Agg")


def cli_killed_after_metrics(part: int) -> list[str]:
    """The command line of a ``kitetow`` process (its arguments follow) that SIGKILLs itself
    right after a training run wrote its metrics part ``part``: the crash-consistency tests
    patch the writer of the run directory in that process only."""
    code = (
        "import os, signal\n"
        "import kitetow.runs.training as training\n"
        "write = training._write_part\n"
        "def killing(run_dir, index, metrics):\n"
        "    write(run_dir, index, metrics)\n"
        f"    if index == {int(part)}:\n"
        "        os.kill(os.getpid(), signal.SIGKILL)\n"
        "training._write_part = killing\n"
        "from kitetow.cli import main\n"
        "main()\n"
    )
    return [sys.executable, "-c", code]


def config_with(**sections: dict[str, Any]) -> Config:
    """The default configuration with some keys of some sections replaced."""
    data = Config().model_dump()
    for name, values in sections.items():
        data[name].update(values)
    return parse_config(data)


def state_at(
    pa: Any,
    x0: float = 0.0,
    y0: float = 0.0,
    theta0: float = np.pi / 3,
    phi0: float = 0.0,
    i_alpha: int = 7,
    i_psi: int = 5,
) -> np.ndarray:
    """A state at rest with the tether at (theta0, phi0)."""
    s = np.zeros(L.N_STATE)
    reset_state(s, pa.p, x0, y0, theta0, phi0, i_alpha, i_psi, 0.0)
    return s


def rollout(
    cfg: Config,
    s: np.ndarray,
    n_steps: int,
    *,
    every: int = 1,
    wind: Any = None,
    cl: float | None = None,
    cd: float | None = None,
    psi: float = 0.0,
    scheme: str | None = None,
    seed: int = 0,
) -> np.ndarray:
    """Integrate with fixed controls; returns the recorded states (rows)."""
    pa = pack(cfg)
    wind = wind or ConstantWind((0.0, 0.0, 0.0))
    ia = int(s[L.S_IALPHA])
    cl = pa.cl[ia] if cl is None else cl
    cd = pa.cd[ia] if cd is None else cd
    step = get_integrator(scheme or cfg.integrator.scheme)
    traj = np.zeros((n_steps // every + 1, L.N_STATE))
    rng = seed_states(seed, 1)[0]
    rows = rollout_fixed(
        s, pa.p, cl, cd, psi, n_steps, every, step, wind.kernel, wind.data, rng, traj
    )
    return traj[:rows]


def reference_aero_force(
    rho: float, area: float, cl: float, cd: float, psi: float, e_r: np.ndarray, v_rel: np.ndarray
) -> np.ndarray:
    """Aerodynamic force written directly from the paper (eq. 1 and the text after it)."""
    e_t = np.cross(e_r, v_rel)
    e_t /= np.linalg.norm(e_t)
    e_n = np.cross(v_rel, e_t)
    e_n /= np.linalg.norm(e_n)
    speed = np.linalg.norm(v_rel)
    lift = 0.5 * rho * area * cl * speed**2 * (np.sin(psi) * e_t + np.cos(psi) * e_n)
    drag = -0.5 * rho * area * cd * speed * v_rel
    return lift + drag


@pytest.fixture
def default_config() -> Config:
    return Config()
