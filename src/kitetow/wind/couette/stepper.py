"""SBDF2 with the linear algebra of all subproblems in single sparse operations.

Dedalus's IMEX step loops over its subproblems in Python: for every Fourier pencil (kx, ky)
of the Couette problem it gathers the coefficients, applies M and L, gathers the nonlinear
terms, solves the pencil's banded system and scatters the solution back, each a library
call on a system of a few hundred unknowns. At the default 48^3 grid that is 576 pencils
(288 per rank on two) and about 40 % of the step, nearly all of it per-call overhead.

:func:`batched_sbdf2` returns a subclass of Dedalus's ``SBDF2`` that computes the same step
with every per-pencil map assembled once into one sparse matrix over the rank's coefficients:

* ``gather``: the field coefficients -> the compressed pencil vectors (the selection of each
  pencil's modes times its right preconditioner), in the layout of Dedalus's coefficient
  systems, so the multistep history and right-hand side stay Dedalus's own;
* ``M`` and ``L``: the block-diagonal mass and linear operators;
* ``gather_F``: the nonlinear terms' coefficients -> the compressed right-hand sides;
* the block-diagonal left-hand side ``a0 M + b0 L``, factorised once per change of the time
  step by one SuperLU call (COLAMD ordering of the transpose, as Dedalus's default solver);
* ``scatter``: the solution -> the field coefficients it covers.

The matrices are found by probing Dedalus's own gather and scatter with index-valued data,
so they are exactly the maps Dedalus applies. The scheme, its coefficients and the evaluation
of the nonlinear terms are unchanged; only the order of floating-point sums differs (results
agree with the library's step to rounding; the turbulent flow then decorrelates as it would
from any rounding change). Written against Dedalus 3.0.
"""

from __future__ import annotations

from functools import cache
from types import ModuleType
from typing import Any

import numpy as np
from scipy import sparse
from scipy.sparse import linalg as spla


def _concat(fields: Any) -> np.ndarray:
    """The coefficient data of ``fields`` (in coefficient layout) as one flat array."""
    return np.concatenate([np.ravel(f.data) for f in fields])


def _probe_rows(system: Any, sps: list[Any]) -> list[np.ndarray]:
    """For each subproblem, the indices of its block in ``system.data`` (C order)."""
    saved = system.data.copy()
    system.data[:] = np.arange(system.data.size, dtype=system.data.dtype)
    rows = [np.asarray(system.get_subdata(sp), dtype=np.int64).ravel() for sp in sps]
    system.data[:] = saved
    return rows


def _probe_selection(buffer: np.ndarray, views: Any, fields: Any) -> np.ndarray:
    """For each entry of ``buffer`` (C order), the flat index into ``_concat(fields)`` that
    Dedalus copies into it, or -1 for entries no field fills."""
    saved = buffer.copy()
    buffer.fill(-1.0)
    offset = 0
    for field, field_views in zip(fields, views, strict=True):
        index = np.arange(offset, offset + field.data.size, dtype=np.float64)
        index = index.reshape(field.data.shape)
        for buffer_view, field_slices in field_views:
            np.copyto(buffer_view, index[field_slices])
        offset += field.data.size
    sel = np.asarray(buffer, dtype=np.int64).ravel().copy()
    buffer[...] = saved
    return sel


def _kron_rows(matrix: Any, nss: int) -> sparse.csr_matrix:
    """``matrix`` applied along axis 0 of an (n, nss) array, as a map on its C-order ravel."""
    m = sparse.csr_matrix(matrix)
    return m if nss == 1 else sparse.kron(m, sparse.identity(nss), format="csr")


class _Operators:
    """The assembled maps of one solver (one MPI rank); see the module docstring."""

    def __init__(self, solver: Any, system: Any, sps: list[Any]) -> None:
        state, f_fields = solver.state, solver.F
        solver.evaluator.require_coeff_space(state)
        solver.evaluator.require_coeff_space(f_fields)
        n_sys = system.data.size
        n_state = sum(f.data.size for f in state)
        n_f = sum(f.data.size for f in f_fields)
        rows = _probe_rows(system, sps)
        g_in, m_op, l_op, g_f, scat, cover = [], [], [], [], [], []
        for sp, r in zip(sps, rows, strict=True):
            nss = len(sp.subsystems)
            sel_in = _probe_selection(sp._input_buffer, sp._input_views, state)
            sel_f = _probe_selection(sp._output_buffer, sp._output_views, f_fields)
            g_in.append(self._placed(_kron_rows(sp.pre_right_pinv, nss), r, sel_in, n_sys, n_state))
            g_f.append(self._placed(_kron_rows(sp.pre_left, nss), r, sel_f, n_sys, n_f))
            m_op.append(self._block(_kron_rows(sp.M_min, nss), r, n_sys))
            l_op.append(self._block(_kron_rows(sp.L_min, nss), r, n_sys))
            # scatter: field entry sel_in[k] <- row k of pre_right @ X_sp (every entry in a
            # pencil's buffer is written, zero where pre_right has no row: invalid modes)
            cover.append(sel_in[sel_in >= 0])
            pr = _kron_rows(sp.pre_right, nss).tocoo()
            keep = sel_in[pr.row] >= 0
            scat.append(
                sparse.coo_matrix(
                    (pr.data[keep], (sel_in[pr.row[keep]], r[pr.col[keep]])), shape=(n_state, n_sys)
                )
            )
        self.gather = _sum_csr(g_in, (n_sys, n_state))
        self.gather_f = _sum_csr(g_f, (n_sys, n_f))
        self.m = _sum_csr(m_op, (n_sys, n_sys))
        self.l = _sum_csr(l_op, (n_sys, n_sys))
        scatter = _sum_csr(scat, (n_state, n_sys))
        covered = np.concatenate(cover) if cover else np.zeros(0, np.int64)
        if np.unique(covered).size != covered.size:
            raise RuntimeError("a field coefficient belongs to two subproblems")
        self.covered = np.sort(covered)
        self.scatter = scatter[self.covered]
        self.lu: Any = None

    @staticmethod
    def _placed(
        op: sparse.csr_matrix, rows: np.ndarray, sel: np.ndarray, n_rows: int, n_cols: int
    ) -> sparse.coo_matrix:
        """``op @ S`` with S the selection ``sel``, its rows placed at ``rows``."""
        coo = op.tocoo()
        keep = sel[coo.col] >= 0
        return sparse.coo_matrix(
            (coo.data[keep], (rows[coo.row[keep]], sel[coo.col[keep]])), shape=(n_rows, n_cols)
        )

    @staticmethod
    def _block(op: sparse.csr_matrix, rows: np.ndarray, n: int) -> sparse.coo_matrix:
        coo = op.tocoo()
        return sparse.coo_matrix((coo.data, (rows[coo.row], rows[coo.col])), shape=(n, n))

    def factorise(self, a0: float, b0: float) -> None:
        lhs = (a0 * self.m + b0 * self.l).tocsr()
        self.lu = spla.splu(lhs.T.tocsc(), permc_spec="COLAMD")

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        return np.asarray(self.lu.solve(rhs, trans="T"))


def _sum_csr(parts: list[sparse.coo_matrix], shape: tuple[int, int]) -> sparse.csr_matrix:
    """The sum of COO blocks (disjoint or not) as one canonical CSR matrix."""
    if not parts:
        return sparse.csr_matrix(shape)
    data = np.concatenate([p.data for p in parts])
    row = np.concatenate([p.row for p in parts])
    col = np.concatenate([p.col for p in parts])
    out = sparse.coo_matrix((data, (row, col)), shape=shape).tocsr()
    out.sum_duplicates()
    return out


def _scatter_state(state: Any, flat: np.ndarray) -> None:
    offset = 0
    for f in state:
        n = f.data.size
        f.data[...] = flat[offset : offset + n].reshape(f.data.shape)
        offset += n


@cache
def batched_sbdf2(d3: ModuleType) -> type:
    """Dedalus's ``SBDF2`` with batched linear algebra (module docstring); pass the class to
    ``problem.build_solver``."""
    base = d3.SBDF2

    class BatchedSBDF2(base):  # type: ignore[misc, valid-type]
        """SBDF2 whose per-subproblem loops are single sparse operations."""

        _ops: _Operators | None = None
        _LHS_params: tuple[float, float] | None  # set by Dedalus's constructor (None)

        def step(self, dt: float, wall_time: float) -> None:
            solver = self.solver
            evaluator = solver.evaluator
            state = solver.state
            if self._ops is None:
                sps = [sp for sp in solver.subproblems if sp.size]
                self._ops = _Operators(solver, self.RHS, sps)
            ops = self._ops
            self.dt.rotate()
            self.dt[0] = dt
            a, b, c = self.compute_coefficients(self.dt, self._iteration)
            self._iteration += 1
            self.MX.rotate()
            self.LX.rotate()
            self.F.rotate()
            mx0, lx0, f0, rhs = self.MX[0], self.LX[0], self.F[0], self.RHS
            params: tuple[float, float] = (a[0], b[0])
            if params != self._LHS_params:
                ops.factorise(*params)
                self._LHS_params = params
            evaluator.require_coeff_space(state)
            x = ops.gather @ _concat(state)
            mx0.data[:] = ops.m @ x
            lx0.data[:] = ops.l @ x
            evaluator.evaluate_scheduled(
                iteration=solver.iteration, wall_time=wall_time, sim_time=solver.sim_time,
                timestep=dt,
            )  # fmt: skip
            evaluator.require_coeff_space(solver.F)
            f0.data[:] = ops.gather_f @ _concat(solver.F)
            np.multiply(c[1], f0.data, out=rhs.data)
            for j in range(2, len(c)):
                self.axpy(a=c[j], x=self.F[j - 1].data, y=rhs.data)
            for j in range(1, len(a)):
                self.axpy(a=-a[j], x=self.MX[j - 1].data, y=rhs.data)
            for j in range(1, len(b)):
                self.axpy(a=-b[j], x=self.LX[j - 1].data, y=rhs.data)
            for field in state:
                field.preset_layout("c")
            flat = _concat(state)
            flat[ops.covered] = ops.scatter @ ops.solve(rhs.data)
            _scatter_state(state, flat)
            solver.sim_time += dt

    return BatchedSBDF2
