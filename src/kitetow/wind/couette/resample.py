"""Resampling of the solver's native grid onto the uniform output grid, in the lab frame.

Spectral in every direction: the Chebyshev series in z evaluated at the output heights
(:func:`lagrange_matrix`), the Fourier series in x and y at the output points
(:func:`fourier_resample`, shifted in x by the moving frame's travel). :class:`Resampler`
turns one native frame (code units, moving frame) into one output frame [m/s].
"""

from __future__ import annotations

import numpy as np

from kitetow.wind.couette.params import CouetteParams


def lagrange_matrix(nodes: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Barycentric interpolation matrix from values at ``nodes`` to ``targets``.

    Exact for the polynomial through the nodes, i.e. the Chebyshev series on its own grid.
    """
    n = nodes.size
    diff = nodes[:, None] - nodes[None, :]
    np.fill_diagonal(diff, 1.0)
    # log-sum to keep the weights in range for large n
    w = 1.0 / np.prod(diff * (2.0 / (nodes.max() - nodes.min())), axis=1)
    m = np.empty((targets.size, n))
    for i, t in enumerate(targets):
        d = t - nodes
        hit = np.flatnonzero(np.abs(d) < 1e-14)
        if hit.size:
            m[i] = 0.0
            m[i, hit[0]] = 1.0
        else:
            q = w / d
            m[i] = q / q.sum()
    return m


def fourier_resample(
    a: np.ndarray, axis: int, n_out: int, shift: float, period: float
) -> np.ndarray:
    """Values of the band-limited periodic series sampled by ``a`` along ``axis`` at the points
    ``i * period / n_out + shift`` (i = 0 .. n_out-1); the Nyquist mode is dropped."""
    n = a.shape[axis]
    c = np.fft.rfft(a, axis=axis)
    kmax = min(n, n_out) // 2  # modes 0..kmax-1 are kept (no Nyquist)
    c = np.take(c, np.arange(kmax), axis=axis)
    if shift != 0.0:
        k = np.arange(kmax)
        phase = np.exp(2j * np.pi * k * shift / period)
        shape = [1] * a.ndim
        shape[axis] = kmax
        c = c * phase.reshape(shape)
    return np.fft.irfft(c, n=n_out, axis=axis) * (n_out / n)


class Resampler:
    """Global Dedalus grid data (scale 1, code units, moving frame) -> one SI lab-frame frame."""

    def __init__(self, p: CouetteParams, z_native: np.ndarray) -> None:
        self.p = p
        nzo, nyo, nxo = p.output_shape
        self.z_out = np.linspace(0.0, p.out_z_max, nzo)  # [m] above ground
        self.y_out = np.arange(nyo) * (p.Ly / nyo)
        self.x_out = np.arange(nxo) * (p.Lx / nxo)
        self.z_native = z_native
        self.mz = lagrange_matrix(z_native, self.z_out / p.delta - 1.0)

    def __call__(self, g: np.ndarray, tau: float) -> np.ndarray:
        """``g``: (3, nx, ny, nz) code units; ``tau``: physical time since the record start [s].
        Returns float32 (3, nzo, nyo, nxo) lab-frame velocity [m/s]."""
        p = self.p
        _, nyo, nxo = p.output_shape
        a = np.einsum("kz,cxyz->ckyx", self.mz, g, optimize=True)
        # lab point X sits at moving-frame coordinate X - (U_W/2) tau
        shift = -(p.velocity_unit * tau) % p.Lx
        a = fourier_resample(a, axis=3, n_out=nxo, shift=shift, period=p.Lx)
        a = fourier_resample(a, axis=2, n_out=nyo, shift=0.0, period=p.Ly)
        a *= p.velocity_unit
        a[0] += p.velocity_unit
        return a.astype(np.float32)
