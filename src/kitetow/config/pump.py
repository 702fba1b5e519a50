"""Configuration of the pumping (yo-yo) ground station: the winch and the pumping episodes.

The section ``[pump]`` is optional: a configuration without it is a towing run, and its dump
(and hence the configuration hash of a run) is the same as before the section existed. The
kite, aero table, bank-angle grid, atmosphere, integrator, wind and initial tether angles are
the shared sections; ``[pump]`` adds what the ground station needs. See ``docs/physics.md``
("Pumping ground station") for the winch model.
"""

from __future__ import annotations

import itertools

from pydantic import Field, model_validator

from kitetow.config.base import StrictModel


class PumpConfig(StrictModel):
    """Pumping ground station at the origin: a speed-controlled winch with a first-order lag."""

    time_constant: float = Field(
        0.2,
        gt=0,
        description=(
            "tau, time constant of the reel speed's first-order response to the commanded "
            "speed [s] (speed loop and drum inertia); must be >= integrator.dt"
        ),
    )
    max_reel_speed: float = Field(
        5.0, gt=0, description="v_r_max, bound of the reel speed and its command, |v_r| [m/s]"
    )
    min_length: float = Field(
        30.0, gt=0, description="L_min, shortest tether: reeling in stops there [m]"
    )
    max_length: float = Field(
        80.0, gt=0, description="L_max, longest tether: reeling out stops there [m]"
    )
    initial_length: float = Field(
        50.0, gt=0, description="L_0, tether length at the start of an episode [m]"
    )
    reel_out_speed: float = Field(
        4.0,
        gt=0,
        description="commanded reel speed of the 'reel out' action [m/s] (v_w/3 at 12 m/s)",
    )
    reel_in_speed: float = Field(
        5.0, gt=0, description="commanded reel-in speed of the 'reel in' action, > 0 [m/s]"
    )
    duration: float = Field(120.0, gt=0, description="pumping episode length [s] (several cycles)")
    reward_scale: float = Field(
        1000.0, gt=0, description="reel energy per unit of reward [J] (reward = E / scale)"
    )
    crash_penalty: float = Field(
        500.0,
        ge=0,
        description=(
            "terminal reward of a crash, subtracted (SARSA and kitetow/KitePump-v0) "
            "[reward units = reward_scale J]"
        ),
    )
    tether_value: float = Field(
        0.0,
        ge=0,
        description=(
            "value kappa of a metre of tether on the drum [N = J/m]; the reward (SARSA and "
            "kitetow/KitePump-v0) is "
            "(E - kappa dL) / reward_scale, the reel energy less the tether paid out, the same "
            "as E over a closed cycle"
        ),
    )
    target_azimuth_deg: float = Field(
        35.0,
        gt=0,
        lt=90,
        description=(
            "guidance: azimuth +-phi_t of the two aim points of the figure eight while "
            "generating; the aim switches side when the kite passes it [deg]"
        ),
    )
    target_elevation_deg: float = Field(
        35.0, gt=0, lt=90, description="guidance: elevation of the figure eight's aim points [deg]"
    )
    recovery_elevation_deg: float = Field(
        80.0,
        gt=0,
        lt=90,
        description="guidance: elevation of the aim point (azimuth 0) while reeling in [deg]",
    )
    length_edges: tuple[float, ...] = Field(
        (50.0, 60.0, 70.0),
        min_length=1,
        description="SARSA observation: edges of the tether-length bins, increasing [m]",
    )

    @model_validator(mode="after")
    def _consistent(self) -> PumpConfig:
        if not self.min_length < self.max_length:
            raise ValueError(
                f"min_length ({self.min_length} m) must be below max_length ({self.max_length} m)"
            )
        if not self.min_length <= self.initial_length <= self.max_length:
            raise ValueError(
                f"initial_length = {self.initial_length} m: expected within [min_length, "
                f"max_length] = [{self.min_length}, {self.max_length}] m"
            )
        edges = self.length_edges
        if any(b <= a for a, b in itertools.pairwise(edges)):
            raise ValueError(f"length_edges = {list(edges)}: expected strictly increasing [m]")
        for key in ("reel_out_speed", "reel_in_speed"):
            value = getattr(self, key)
            if value > self.max_reel_speed:
                raise ValueError(
                    f"{key} = {value} m/s: expected at most max_reel_speed "
                    f"({self.max_reel_speed} m/s)"
                )
        return self
