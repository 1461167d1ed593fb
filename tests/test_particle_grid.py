"""fluid_ref.particle_grid: the kernel transfer between grains and a staggered grid, 2D and 3D.

Checked against conservation laws and a quadrature done here: the volumes and forces spread
keep their sums to round-off (also for a kernel far narrower than a cell, and for a grain
against a wall or in a corner); interpolation is the transpose of spreading under the
cell-volume inner product; a lone grain's fraction in its cell is V_p / V_cell times the
kernel's integral over the cell, integrated here by scipy's quad from the kernel's formula.
"""
import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.integrate import quad

from fluid_ref.particle_grid import ParticleGrid

D = 1.0e-3
GRIDS = {2: SimpleNamespace(lower=(-0.01, 0.0), upper=(0.01, 0.012), shape=(10, 6)),
         3: SimpleNamespace(lower=(-0.01, 0.0, -0.008), upper=(0.01, 0.012, 0.008),
                            shape=(10, 6, 8))}


def points(dim, n, seed=3):
    g = GRIDS[dim]
    p = np.random.default_rng(seed).uniform(g.lower, g.upper, (n, dim))
    p[0], p[1] = g.lower, g.upper                       # two corners: the kernel mirrored
    return p


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("half_width", [1.5 * D, 0.05 * D])      # 3 d wide; far below a cell
def test_volume_and_force_sums_are_kept(dim, half_width):
    t = ParticleGrid(GRIDS[dim], half_width)
    p = points(dim, 40)
    st = t.stencils(p)
    rng = np.random.default_rng(4)
    vol = rng.uniform(0.5, 1.5, len(p)) * math.pi / 6 * D ** 3
    phi = t.solid_fraction(st, vol)
    assert phi.shape == GRIDS[dim].shape and phi.min() >= 0
    assert phi.sum() * t.cell_volume == pytest.approx(vol.sum(), rel=1e-13)
    force = rng.normal(size=(len(p), dim))
    dens = t.spread(st, force)
    for a, f in enumerate(dens):
        assert f.shape[a] == GRIDS[dim].shape[a] + 1
        assert f.sum() * t.cell_volume == pytest.approx(force[:, a].sum(), abs=1e-13 * np.abs(force).sum())
        # the wall faces of a component get nothing: the fluid takes the whole force
        assert not np.take(f, [0, -1], axis=a).any()


@pytest.mark.parametrize("dim", [2, 3])
def test_interpolation_is_the_transpose_of_spreading(dim):
    t = ParticleGrid(GRIDS[dim], 1.5 * D)
    p = points(dim, 30)
    st = t.stencils(p)
    rng = np.random.default_rng(5)
    force = rng.normal(size=(len(p), dim))
    dens = t.spread(st, force)
    fields = tuple(rng.normal(size=f.shape) for f in dens)
    grid_side = sum(np.sum(f * u) for f, u in zip(dens, fields)) * t.cell_volume
    grain_side = np.sum(force * t.interpolate(st, fields))
    assert grid_side == pytest.approx(grain_side, rel=1e-12, abs=1e-12)
    # a uniform field is interpolated exactly (the weights sum to one)
    const = tuple(np.full(f.shape, 0.7 + a) for a, f in enumerate(dens))
    assert np.allclose(t.interpolate(st, const), 0.7 + np.arange(dim), rtol=0, atol=1e-14)


def _cell_integral(half_width, lo, hi):
    """Integral of the cosine kernel (1 + cos(pi r / b)) / (2 b) over [lo, hi], by quadrature."""
    return quad(lambda r: (1 + math.cos(math.pi * r / half_width)) / (2 * half_width)
                if abs(r) < half_width else 0.0, lo, hi, points=[-half_width, half_width])[0]


@pytest.mark.parametrize("dim", [2, 3])
def test_lone_grain_fraction(dim):
    """A grain at a cell centre, cells 2 d wide, b = 1.5 d: its cell holds V_p / V_cell times
    the kernel's cell integral per axis (each ~0.942), the six (four) neighbours the rest."""
    g = GRIDS[dim]
    t = ParticleGrid(g, 1.5 * D)
    centre = np.array([lo + (n // 2 + 0.5) * (hi - lo) / n
                       for lo, hi, n in zip(g.lower, g.upper, g.shape)])
    vol = math.pi / 6 * D ** 3
    phi = t.solid_fraction(t.stencils(centre[None, :]), [vol])
    h = np.array(t.spacing)
    per_axis = [_cell_integral(1.5 * D, -0.5 * hh, 0.5 * hh) for hh in h]
    idx = tuple(n // 2 for n in g.shape)
    assert phi[idx] == pytest.approx(vol / t.cell_volume * np.prod(per_axis), rel=1e-12)
    assert phi.sum() * t.cell_volume == pytest.approx(vol, rel=1e-13)


def test_grain_near_a_wall_keeps_its_full_sum_and_its_mirrored_shape():
    """A grain 0.3 d above the floor: the kernel's lower 1.2 d lie beyond the floor and are
    mirrored back, so the bottom cell holds the integral of the kernel over [-1.5 d, h - 0.3 d]
    folded at the floor: int_{-0.3d}^{h-0.3d} K + int_{-1.5d}^{-0.3d} K (quadrature here)."""
    g = GRIDS[2]
    t = ParticleGrid(g, 1.5 * D)
    x = g.lower[0] + 4.5 * t.spacing[0]                  # a cell centre in x
    p = np.array([[x, 0.3 * D]])
    st = t.stencils(p)
    vol = 1.0
    phi = t.solid_fraction(st, [vol])
    hx, hy = t.spacing
    wx = _cell_integral(1.5 * D, -0.5 * hx, 0.5 * hx)
    wy = _cell_integral(1.5 * D, -0.3 * D, hy - 0.3 * D) + _cell_integral(1.5 * D, -1.5 * D, -0.3 * D)
    assert phi[4, 0] * t.cell_volume == pytest.approx(wx * wy, rel=1e-12)
    assert phi.sum() * t.cell_volume == pytest.approx(vol, rel=1e-14)
    f = t.spread(st, np.array([[0.0, 2.0]]))
    assert f[1].sum() * t.cell_volume == pytest.approx(2.0, rel=1e-14)


def test_points_outside_refused():
    t = ParticleGrid(GRIDS[2], 1.5 * D)
    with pytest.raises(ValueError, match="outside the grid"):
        t.stencils(np.array([[0.0, -1e-4]]))


def test_no_negative_weight_at_the_support_edges():
    """Resistances must stay >= 0 on every face: the kernel's integral is flat at the
    support's edges, so a control volume that the support just touches (a bound within
    1e-7 of x +- b) gets the difference of two nearly equal numbers, which rounded to -2e-16
    (a 3D run stopped on it).  Points just inside each bound's reach, every weight >= 0."""
    t = ParticleGrid(GRIDS[2], 1.5 * D)
    bounds = np.concatenate([t._cell_bounds[0][1:-1], t._face_bounds[0][1:-1]])
    x = np.concatenate([bounds + s * (1.5 * D - k * 1e-10)
                        for s in (-1, 1) for k in range(1, 200)])
    x = x[(x > GRIDS[2].lower[0]) & (x < GRIDS[2].upper[0])]
    st = t.stencils(np.column_stack([x, np.full(len(x), 0.006)]))
    assert min(st.cell[0][1].min(), st.face[0][1].min()) >= 0.0
    for f in t.spread(st, np.ones(st.count)):
        assert f.min() >= 0.0
