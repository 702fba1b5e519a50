"""A Couette generation: spin-up until steady, record the frames, checkpoint, resume.

:func:`generate_couette` returns the cached field or runs a :class:`Generation` on every MPI
rank: a small state machine with two named states (:class:`Phase`), ``SPINUP`` (step, watch the
diagnostics, decide when the flow is statistically steady) and ``RECORD`` (step, interpolate
each due frame in time, resample it onto the output grid and append it to the frames file),
checkpointed atomically every ``checkpoint_every`` wall seconds into a work directory beside
the output and resumed from there after a kill. At the end the frames are written through the
gridded writer (:func:`~kitetow.wind.couette.output.write_output`).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import time
from enum import StrEnum
from pathlib import Path
from types import ModuleType
from typing import IO, Any

import numpy as np

from kitetow._io import open_npz, savez
from kitetow.wind.cache import cached_path, param_digest
from kitetow.wind.couette.errors import CouetteBlowupError, CouetteSpinupError
from kitetow.wind.couette.output import existing_ok, write_output
from kitetow.wind.couette.params import KIND, CouetteParams, describe
from kitetow.wind.couette.progress import Progress
from kitetow.wind.couette.resample import Resampler
from kitetow.wind.couette.solver import LAMINAR_TAU, Simulation, import_dedalus, mpi_comm

_BLOWUP_SPEED = 5.0  # |u| above 5 (U_W/2) = 2.5 U_W means the run has blown up


# ==================================================================== steadiness
def _window_means(hist: np.ndarray, t: float, w: float) -> tuple[np.ndarray, np.ndarray] | None:
    """Means of columns 1.. of ``hist`` (t, ...) over (t-2w, t-w] and (t-w, t]."""
    if hist.shape[0] < 4 or t - hist[0, 0] < 2 * w:
        return None
    tt = hist[:, 0]
    a = hist[(tt > t - 2 * w) & (tt <= t - w), 1:]
    b = hist[tt > t - w, 1:]
    if a.shape[0] < 2 or b.shape[0] < 2:
        return None
    return a.mean(axis=0), b.mean(axis=0)


def _is_steady(hist: np.ndarray, t: float, w: float, tol: float) -> tuple[bool, str]:
    """Steadiness test on the wall shear and kinetic energy history (code units)."""
    m = _window_means(hist, t, w)
    if m is None:
        return False, "not enough history"
    a, b = m
    rel = np.abs(b - a) / np.maximum(np.abs(b), 1e-12)
    msg = (
        f"wall shear {a[0]:.3f} -> {b[0]:.3f} (laminar 1), kinetic energy {a[1]:.4f} -> {b[1]:.4f}"
    )
    return bool(np.all(rel < tol)), msg


# ==================================================================== checkpoints and frames
def work_dir(out: Path, digest: str) -> Path:
    """The work directory (checkpoint, frames so far) of the generation of ``out``."""
    return out.with_name(f".{out.name}.work-{digest}")


def _save_checkpoint(path: Path, state: dict[str, Any]) -> None:
    savez(path, {k: np.asarray(v) for k, v in state.items()})


def _load_checkpoint(path: Path) -> dict[str, Any] | None:
    if not path.exists():
        return None
    with open_npz(path) as z:
        return {k: z[k] for k in z.files}


# ==================================================================== the state machine
class Phase(StrEnum):
    """The state of a generation (stored by name in the checkpoint)."""

    SPINUP = "spinup"
    RECORD = "record"


class Generation:
    """One generation on every rank: the state, its checkpoint, the steps of each phase.

    The state is what the checkpoint holds: the solver's (coefficients, time, iteration, time
    step), :attr:`phase`, the record's start :attr:`t_rec0` and frame count :attr:`n_done`,
    the diagnostics history :attr:`hist` ``(t, tau_w, ke)``, the native-grid sums
    :attr:`stats` and the record's wall-shear sum :attr:`tau_rec` (code units), and the wall
    time of earlier attempts [s]. Rank 0 alone writes files.
    """

    def __init__(
        self,
        p: CouetteParams,
        d3: ModuleType,
        comm: Any,
        out: Path,
        work: Path,
        show: bool,
        checkpoint_every: float,
    ) -> None:
        self.p, self.comm, self.out, self.work = p, comm, out, work
        self.show = show
        self.checkpoint_every = checkpoint_every
        self.rank = comm.rank
        self.wall0 = time.perf_counter()
        self.sim = Simulation(p, d3)
        self.solver = self.sim.solver
        self.tu = p.time_unit
        self.frame_nd = p.frame_interval / self.tu
        self.n_frames = p.n_frames
        self.frame_bytes = 4 * 3 * int(np.prod(p.output_shape))
        self.ckpt_path = work / "checkpoint.npz"
        self.frames_path = work / "frames.f32"
        self.resampler = Resampler(p, self.sim.z_native) if self.rank == 0 else None
        self.phase = Phase.SPINUP
        self.t_rec0 = math.nan
        self.n_done = 0
        self.hist = np.zeros((0, 3))  # (t, tau_w, ke) in code units
        self.stats = np.zeros(
            (6, p.nz)
        )  # sums over frames of <u>, <u^2>, <v^2>, <w^2>, <uw>, count
        self.tau_rec = np.zeros(2)  # sum of wall shear during the record, count
        self.wall_prev = 0.0
        self.frames_fh: IO[bytes] | None = None
        self.last_ckpt = 0.0
        self.prog: Progress

    # ------------------------------------------------------------ state: fresh or resumed
    def start(self) -> None:
        """Load the checkpoint (or the initial condition) and open the frames file."""
        sim, solver, rank = self.sim, self.solver, self.rank
        ck = _load_checkpoint(self.ckpt_path)
        if ck is not None:
            sim.load_coeffs(ck["u_c"], ck["p_c"])
            solver.sim_time = solver.initial_sim_time = float(ck["sim_time"])
            solver.iteration = solver.initial_iteration = int(ck["iteration"])
            sim.cfl.stored_dt = float(ck["dt"])
            self.phase = Phase(str(ck["phase"]))
            self.t_rec0 = float(ck["t_rec0"])
            self.n_done = int(ck["n_done"])
            self.hist = np.asarray(ck["hist"])
            self.stats = np.asarray(ck["stats"])
            self.tau_rec = np.asarray(ck["tau_rec"])
            self.wall_prev = float(ck["wall"])
            if rank == 0 and self.frames_path.exists():
                with open(self.frames_path, "r+b") as fh:
                    fh.truncate(self.n_done * self.frame_bytes)
        else:
            sim.initialise(np.random.default_rng(self.p.seed))
            if rank == 0 and self.frames_path.exists():
                self.frames_path.unlink()
        self.comm.Barrier()
        self.frames_fh = open(self.frames_path, "ab") if rank == 0 else None  # noqa: SIM115

    def checkpoint(self) -> None:
        """Write the state atomically (collective; rank 0 writes)."""
        u_c, p_c = self.sim.global_coeffs()
        if self.rank == 0:
            assert self.frames_fh is not None
            self.frames_fh.flush()
            os.fsync(self.frames_fh.fileno())
            _save_checkpoint(
                self.ckpt_path,
                {
                    "u_c": u_c,
                    "p_c": p_c,
                    "sim_time": self.solver.sim_time,
                    "iteration": self.solver.iteration,
                    "dt": self.sim.cfl.stored_dt,
                    "phase": str(self.phase),
                    "t_rec0": self.t_rec0,
                    "n_done": self.n_done,
                    "hist": self.hist,
                    "stats": self.stats,
                    "tau_rec": self.tau_rec,
                    "wall": self.wall_prev + time.perf_counter() - self.wall0,
                },
            )
        self.comm.Barrier()
        self.last_ckpt = time.perf_counter()

    def emit(self, local_g: np.ndarray, tau_s: float) -> None:
        """Append one frame (local grid data, ``tau_s`` [s] after the record start)."""
        g = self.sim.gather_grid(local_g)
        if self.rank == 0:
            assert g is not None
            assert self.resampler is not None
            assert self.frames_fh is not None
            self.frames_fh.write(self.resampler(g, tau_s).tobytes())
            # native-grid horizontal statistics (code units, moving frame)
            stats = self.stats
            um = g[0].mean(axis=(0, 1))
            stats[0] += um
            stats[1] += (g[0] ** 2).mean(axis=(0, 1))
            stats[2] += (g[1] ** 2).mean(axis=(0, 1))
            stats[3] += (g[2] ** 2).mean(axis=(0, 1))
            stats[4] += (g[0] * g[2]).mean(axis=(0, 1))
            stats[5] += 1.0

    # ------------------------------------------------------------ the phases
    def _check_blowup(
        self, t_prev: float, dt: float, tau_w: float, ke: float, speed: float
    ) -> None:
        if not (math.isfinite(ke) and math.isfinite(tau_w) and speed < _BLOWUP_SPEED):
            p, tu = self.p, self.tu
            raise CouetteBlowupError(
                f"Couette flow blew up at t = {t_prev * tu:.2f} s (time unit {t_prev:.3f}, "
                f"iteration {self.solver.iteration}, dt = {dt * tu:.4g} s): max |u| = "
                f"{speed * p.velocity_unit:.3g} m/s, kinetic energy {ke:.3g}; {describe(p)}. "
                "Lower dt_max or cfl_safety, raise the resolution or sgs_coefficient."
            )

    def _spun_up(self, t: float, tau_w: float, dt: float) -> bool:
        """Whether the spin-up ends at code time ``t``; raises if it cannot end well."""
        p, tu = self.p, self.tu
        t_s = t * tu
        re_tau = math.sqrt(max(p.Re * tau_w, 0.0))
        self.prog.spinup(t_s, f"Re_tau {re_tau:5.1f} dt {dt * tu:.3f} s")
        if t_s < p.min_spinup:
            return False
        w = p.steady_window / tu
        steady, msg = _is_steady(self.hist, t, w, p.steady_tol)
        recent = self.hist[self.hist[:, 0] > t - w, 1]
        if p.require_turbulence and recent.size and recent.mean() < 1.2 * LAMINAR_TAU:
            raise CouetteSpinupError(
                f"the flow relaminarised by t = {t_s:.0f} s ({msg}); {describe(p)}. "
                "Raise Re, the box size or init_amplitude."
            )
        if p.spinup_mode == "fixed" or steady:  # a fixed spin-up still checks turbulence
            return True
        if t_s >= p.max_spinup:
            raise CouetteSpinupError(
                f"no statistically steady state after max_spinup = {p.max_spinup:g} s "
                f"({msg}, tolerance {p.steady_tol:g}); {describe(p)}. "
                "Raise max_spinup or steady_tol."
            )
        return False

    def _begin_record(self, t: float) -> None:
        """SPINUP -> RECORD at code time ``t``: the first frame, then a checkpoint."""
        self.phase = Phase.RECORD
        self.t_rec0 = t
        self.emit(self.sim.grid_scale1(np.array(self.sim.u["c"])), 0.0)
        self.n_done = 1
        self.checkpoint()

    def _record_frames(self, t_prev: float, t: float, prev_c: np.ndarray, dt: float) -> None:
        """Emit the frames due in (t_prev, t], linear in time between the two states."""
        p, sim = self.p, self.sim
        g_prev = g_now = None
        while (
            self.n_done < self.n_frames and self.t_rec0 + self.n_done * self.frame_nd <= t + 1e-12
        ):
            tf = self.t_rec0 + self.n_done * self.frame_nd
            if g_prev is None:
                g_prev = sim.grid_scale1(prev_c)
                g_now = sim.grid_scale1(np.array(sim.u["c"]))
            assert g_now is not None
            wgt = (tf - t_prev) / (t - t_prev)
            self.emit((1.0 - wgt) * g_prev + wgt * g_now, self.n_done * p.frame_interval)
            self.n_done += 1
        if g_prev is not None:
            self.prog.record(
                self.n_done * p.frame_interval,
                f"frame {self.n_done}/{self.n_frames} dt {dt * self.tu:.3f} s",
            )

    def step(self) -> None:
        """One solver step and what the current phase does after it."""
        sim, solver = self.sim, self.solver
        dt = sim.cfl.compute_timestep()
        t_prev = solver.sim_time
        prev_c = np.array(sim.u["c"]) if self.phase is Phase.RECORD else None
        solver.step(dt)
        t = solver.sim_time
        if sim.monitor_fresh():
            tau_w, ke, speed = sim.diagnostics()
            self._check_blowup(t_prev, dt, tau_w, ke, speed)
            self.hist = np.vstack([self.hist, [t_prev, tau_w, ke]])
            if sim.ell2 is not None:
                sim.set_sgs_length(tau_w)
            if self.phase is Phase.RECORD:
                self.tau_rec += (tau_w, 1.0)
            elif self._spun_up(t, tau_w, dt):
                self._begin_record(t)
                return
        if self.phase is Phase.RECORD and prev_c is not None:
            self._record_frames(t_prev, t, prev_c, dt)
        # collective decision (wall clocks differ between ranks)
        due = time.perf_counter() - self.last_ckpt > self.checkpoint_every
        if self.comm.size > 1:
            due = bool(self.comm.bcast(due, root=0))
        if due:
            self.checkpoint()

    # ------------------------------------------------------------ the whole run
    def run(self) -> None:
        """Start or resume, step until every frame is recorded, write the output (rank 0)."""
        self.start()
        self.prog = Progress(self.show, self.p)
        self.last_ckpt = time.perf_counter()
        try:
            while self.n_done < self.n_frames:
                self.step()
        finally:
            self.prog.stop()
            if self.frames_fh is not None:
                self.frames_fh.flush()
                self.frames_fh.close()
        wall_total = self.wall_prev + time.perf_counter() - self.wall0
        if self.rank == 0:
            assert self.resampler is not None
            write_output(
                self.p, self.out, self.frames_path, self.resampler, self.t_rec0 * self.tu,
                self.hist, self.stats, self.tau_rec, wall_total, self.comm.size,
            )  # fmt: skip
            shutil.rmtree(self.work, ignore_errors=True)


# ==================================================================== generation
def generate_couette(
    params: CouetteParams,
    out: Path | None = None,
    *,
    progress: bool = True,
    resume: bool = True,
    checkpoint_every: float = 60.0,
) -> Path:
    """Generate (or fetch from the cache) a turbulent plane Couette wind field.

    Parameters
    ----------
    params
        The physical and numerical parameters (SI units), e.g. ``PRESETS["quick"]``.
    out
        Output netCDF file; default ``cached_path("couette", params.to_dict())``. If it already
        holds a field with the same ``param_hash`` it is returned at once.
    progress
        Show a rich progress bar (simulated time and ETA) on rank 0.
    resume
        Continue from the last checkpoint of an interrupted generation with equal parameters
        (``False``: start again and overwrite it).
    checkpoint_every
        Wall-clock interval between checkpoints [s].

    Returns
    -------
    Path
        The netCDF file (on every MPI rank; only rank 0 writes it).

    Raises
    ------
    CouetteBlowupError
        NaN or runaway velocity (names the simulated time and the parameters).
    CouetteSpinupError
        The flow relaminarised or did not become steady within ``params.max_spinup``.
    ImportError
        Dedalus is not installed (with the install command).

    Notes
    -----
    Run under ``mpirun -n N`` to use N cores (or :func:`launch_mpi`); on one process it runs
    serially. Cost: see the module docstring and docs/wind-couette.md.
    """
    pdict = params.to_dict()
    digest = param_digest(pdict)
    out = Path(out) if out is not None else cached_path(KIND, pdict)
    if existing_ok(out, digest):
        return out
    d3 = import_dedalus()
    comm = mpi_comm()
    rank = comm.rank
    work = work_dir(out, digest)
    if rank == 0:
        out.parent.mkdir(parents=True, exist_ok=True)
        if not resume and work.exists():
            shutil.rmtree(work)
        work.mkdir(parents=True, exist_ok=True)
        (work / "params.json").write_text(json.dumps(pdict, indent=1, sort_keys=True))
    comm.Barrier()
    Generation(params, d3, comm, out, work, progress and rank == 0, checkpoint_every).run()
    comm.Barrier()
    return out
