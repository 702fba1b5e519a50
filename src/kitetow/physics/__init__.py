"""Kite + vehicle physics: layouts, equations of motion, integrators and decision kernels.

The physics never imports :mod:`kitetow.wind`; it receives a compiled wind sampler
``wind(wdata, wrng, t, x, y, z) -> (u_x, u_y, u_z)`` and its data as arguments.
"""

from kitetow.physics import layout
from kitetow.physics.decision import (
    N_ACTIONS,
    apply_action,
    integrate_interval,
    reset_state,
    rollout_fixed,
    run_decision,
)
from kitetow.physics.dynamics import accelerations, aero_force, aerodynamic_force
from kitetow.physics.integrators import (
    INTEGRATORS,
    ORDER,
    STAGES,
    Integrator,
    get_integrator,
    integrator,
    project,
)
from kitetow.physics.params import PhysicsArrays, pack

__all__ = [
    "INTEGRATORS",
    "N_ACTIONS",
    "ORDER",
    "STAGES",
    "Integrator",
    "PhysicsArrays",
    "accelerations",
    "aero_force",
    "aerodynamic_force",
    "apply_action",
    "get_integrator",
    "integrate_interval",
    "integrator",
    "layout",
    "pack",
    "project",
    "reset_state",
    "rollout_fixed",
    "run_decision",
]
