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
from numba import njit

#: default relative residual |rhs - L phi| / |rhs| at which CG stops
TOLERANCE = 1e-12
#: CG gives up after this many iterations (RuntimeError); a smooth c needs ~10
MAX_ITERATIONS = 500


def _dot(x: np.ndarray, y: np.ndarray) -> float:
    """sum(x y) without BLAS (a threaded BLAS dot is ~100x slower on a busy machine)."""
    return float(np.sum(x * y))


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
        n3 = self.shape + (1,) * (3 - self.dim)     # 2D as 3D, one cell deep
        faces = [np.ascontiguousarray(c).reshape(tuple(n + (b == a) for b, n in enumerate(n3)))
                 for a, c in enumerate(coefficient)]
        if self.dim == 2:
            faces.append(np.zeros(n3[:2] + (2,)))    # the z faces: walls only, never read
        inverse_h2 = np.array([h ** -2 for h in self.spacing] + [0.0] * (3 - self.dim))
        out = np.empty(n3)
        _weighted_laplacian(np.ascontiguousarray(phi).reshape(n3), faces[0], faces[1], faces[2],
                            inverse_h2, out)
        return out.reshape(self.shape)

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
        norm_rhs = np.sqrt(_dot(rhs, rhs))
        phi = np.zeros(self.shape)
        if norm_rhs == 0.0:
            self.iterations = 0
            return phi
        r = rhs.copy()
        z = precondition(r)
        p = z.copy()
        rz = _dot(r, z)
        for it in range(1, MAX_ITERATIONS + 1):
            q = self.apply(coefficient, p)
            alpha = rz / _dot(p, q)
            phi += alpha * p
            r -= alpha * q
            if np.sqrt(_dot(r, r)) <= tolerance * norm_rhs:
                self.iterations = it
                return phi - phi.mean()
            z = precondition(r)
            rz, rz_old = _dot(r, z), rz
            p = z + (rz / rz_old) * p
        raise RuntimeError(f"pressure CG did not reach the relative residual {tolerance:g} in "
                           f"{MAX_ITERATIONS} iterations (now {np.sqrt(_dot(r, r)) / norm_rhs:.2e}); "
                           f"the fluid fraction or the resistance varies too sharply")


@njit(cache=True)
def _weighted_laplacian(phi, c0, c1, c2, inverse_h2, out):
    """out = div(c grad phi) on (n0, n1, n2) cells, c_a on the faces, no flux through walls."""
    n0, n1, n2 = phi.shape
    for i in range(n0):
        for j in range(n1):
            for k in range(n2):
                p = phi[i, j, k]
                s = 0.0
                if i > 0:
                    s += c0[i, j, k] * (phi[i - 1, j, k] - p) * inverse_h2[0]
                if i < n0 - 1:
                    s += c0[i + 1, j, k] * (phi[i + 1, j, k] - p) * inverse_h2[0]
                if j > 0:
                    s += c1[i, j, k] * (phi[i, j - 1, k] - p) * inverse_h2[1]
                if j < n1 - 1:
                    s += c1[i, j + 1, k] * (phi[i, j + 1, k] - p) * inverse_h2[1]
                if k > 0:
                    s += c2[i, j, k] * (phi[i, j, k - 1] - p) * inverse_h2[2]
                if k < n2 - 1:
                    s += c2[i, j, k + 1] * (phi[i, j, k + 1] - p) * inverse_h2[2]
                out[i, j, k] = s
