"""The pressure Poisson equation of the MAC grid with zero-flux (Neumann) walls, 2D and 3D.

Solves  div(c grad phi) = rhs  at the cell centres, c > 0 given on the faces (one array per
axis, ``face_shape(a)``), every wall face carrying no flux:

    (L phi)_i = sum_a [c_{i+1/2} (phi_{i+1} - phi_i) - c_{i-1/2} (phi_i - phi_{i-1})] / h_a^2

* c constant: a direct solve by the type-II discrete cosine transform.  The cosines
  cos(pi k (i + 1/2) / n) are the exact eigenvectors of the 1D Neumann second difference,
  eigenvalue -4 sin^2(pi k / (2 n)) / h^2, so the solve inverts the discrete operator to
  round-off (and the projected velocity is divergence-free to round-off), in O(N log N).
* c variable: preconditioned conjugate gradients; the preconditioner is the DCT solve
  scaled by s = c_cell^(-1/2) on both sides, M^-1 r = s L0^+ (s r), which is exact where c
  is locally constant: div(c grad(s psi)) = s^-1 L0 psi + O(grad c), so the iteration only
  has to remove the part from the variation of c (measured: a few iterations for a smooth
  fraction field; the count is kept in ``iterations``).
* The null space: L annihilates constants, so rhs must have zero sum (the caller makes it
  so; here the mean is removed to round-off), and the solution is returned with zero mean.

Units: c dimensionless, h in m, rhs in (unit of phi) m^-2.
"""
from __future__ import annotations

import numpy as np
import scipy.fft

#: default relative residual |rhs - L phi| / |rhs| at which CG stops
TOLERANCE = 1e-12
#: CG gives up after this many iterations (RuntimeError); a smooth c needs ~10
MAX_ITERATIONS = 500


class NeumannPoisson:
    """Solver for div(c grad phi) = rhs on ``shape`` cells of ``spacing`` (m), walls zero-flux."""

    def __init__(self, shape, spacing, workers: int = 1):
        self.shape, self.spacing = tuple(shape), tuple(float(h) for h in spacing)
        self.dim = len(self.shape)
        self.workers = workers
        eigenvalue = np.zeros(self.shape)
        for a, (n, h) in enumerate(zip(self.shape, self.spacing)):
            lam = -4.0 * np.sin(np.pi * np.arange(n) / (2 * n)) ** 2 / h ** 2
            eigenvalue = eigenvalue + lam.reshape([-1 if b == a else 1 for b in range(self.dim)])
        eigenvalue.flat[0] = 1.0            # the constant mode: its coefficient is set to 0
        self._inverse_eigenvalue = 1.0 / eigenvalue
        self._inverse_eigenvalue.flat[0] = 0.0
        self.iterations = 0

    def solve_laplace(self, rhs: np.ndarray) -> np.ndarray:
        """L0^+ rhs: the zero-mean solution of lap phi = rhs - mean(rhs) (c = 1), by DCT."""
        r = scipy.fft.dctn(rhs, type=2, norm="ortho", workers=self.workers)
        r *= self._inverse_eigenvalue
        return scipy.fft.idctn(r, type=2, norm="ortho", workers=self.workers)

    def apply(self, coefficient, phi: np.ndarray) -> np.ndarray:
        """L phi = div(c grad phi) with zero flux through the walls."""
        out = np.zeros(self.shape)
        for a, h in enumerate(self.spacing):
            inner = [slice(None)] * self.dim
            inner[a] = slice(1, -1)
            flux = coefficient[a][tuple(inner)] * np.diff(phi, axis=a)
            pad = [(0, 0)] * self.dim
            pad[a] = (1, 1)
            out += np.diff(np.pad(flux, pad), axis=a) / h ** 2
        return out

    def solve(self, coefficient, rhs: np.ndarray, tolerance: float = TOLERANCE) -> np.ndarray:
        """phi (zero mean) with div(c grad phi) = rhs - mean(rhs); c a tuple of face arrays."""
        rhs = rhs - rhs.mean()
        inner = [c[tuple(slice(1, -1) if b == a else slice(None) for b in range(self.dim))]
                 for a, c in enumerate(coefficient)]
        c0 = inner[0].flat[0]
        if all(np.all(c == c0) for c in inner):
            self.iterations = 0
            return self.solve_laplace(rhs) / c0
        return self._cg(coefficient, rhs, tolerance)

    def _cell_scale(self, coefficient) -> np.ndarray:
        """s = c_cell^(-1/2), c_cell the mean of the coefficient on a cell's 2 dim faces."""
        total = np.zeros(self.shape)
        for a, c in enumerate(coefficient):
            lo = [slice(None)] * self.dim
            hi = [slice(None)] * self.dim
            lo[a], hi[a] = slice(0, -1), slice(1, None)
            total += c[tuple(lo)] + c[tuple(hi)]
        return 1.0 / np.sqrt(total / (2 * self.dim))

    def _cg(self, coefficient, rhs, tolerance):
        s = self._cell_scale(coefficient)
        precondition = lambda r: s * self.solve_laplace(s * r)   # noqa: E731
        norm_rhs = np.sqrt(np.vdot(rhs, rhs))
        phi = np.zeros(self.shape)
        if norm_rhs == 0.0:
            self.iterations = 0
            return phi
        r = rhs.copy()
        z = precondition(r)
        p = z.copy()
        rz = np.vdot(r, z)
        for it in range(1, MAX_ITERATIONS + 1):
            q = self.apply(coefficient, p)
            alpha = rz / np.vdot(p, q)
            phi += alpha * p
            r -= alpha * q
            if np.sqrt(np.vdot(r, r)) <= tolerance * norm_rhs:
                self.iterations = it
                return phi - phi.mean()
            z = precondition(r)
            rz, rz_old = np.vdot(r, z), rz
            p = z + (rz / rz_old) * p
        raise RuntimeError(f"pressure CG did not reach the relative residual {tolerance:g} in "
                           f"{MAX_ITERATIONS} iterations (now {np.sqrt(np.vdot(r, r)) / norm_rhs:.2e}); "
                           f"the fluid fraction or the resistance varies too sharply")
