"""fluid_ref.navier_stokes against published and exact results (see docs/navier_stokes.md).

1. the lid-driven cavity at Re 100 and 1000 against Ghia, Ghia & Shin 1982 (tests/cavity_reference.py);
2. Taylor–Green decay, 2D and 3D: an exact solution; second order in space;
3. continuity with a moving fluid fraction, and div u = 0 with eps == 1, to round-off;
4. a uniform body force in a closed box: the walls take all of the impulse (hand-computed);
5. the implicit resistance: the backward-Euler factor, any beta at the advective dt;
6. checkpoints: 2N steps == N steps, to_state, a new solver, from_state, N steps, bit for bit.
"""
import numpy as np
import pytest

from cavity_reference import cavity_errors
from fluid_ref import NavierStokes, UniformGrid

FREE_SLIP = {w: "free-slip" for w in ("left", "right", "bottom", "top", "front", "back")}


def _walls(dim, walls):
    return {k: v for k, v in walls.items() if dim == 3 or k not in ("front", "back")}


# ---- 1. the lid-driven cavity ------------------------------------------------------------------
@pytest.mark.parametrize("reynolds, tolerance", [(100, 0.01), (1000, 0.1)])
def test_cavity_matches_ghia_centrelines(reynolds, tolerance):
    """32 x 32 cells marched to steady state (one-step max|du/dt| < 1e-4; t ~ 14 at Re 100,
    ~51 at Re 1000), against Ghia's 17-point tables.  Measured max errors (u, v): Re 100
    0.0039, 0.0067 (64^2: 0.0043, 0.0081, within Ghia's own 129-grid accuracy); Re 1000
    0.075, 0.083 (64^2: 0.018, 0.016; 128^2: 0.0046, 0.0095, benchmarks/bench_cavity.py).  With the limiter
    switched off (first-order upwind) the same runs give 0.022, 0.022 and 0.19, 0.20: the
    tolerances 0.01 and 0.1 sit between, so they hold the scheme to second order."""
    u_error, v_error, steps, time = cavity_errors(32, reynolds, t_end=100.0)
    print(f"cavity Re {reynolds}, 32^2: max |u - Ghia| {u_error:.4f}, max |v - Ghia| "
          f"{v_error:.4f}, {steps} steps to t = {time:.2f}")
    assert time < 100.0, "the cavity did not reach steady state"
    assert u_error < tolerance and v_error < tolerance


# ---- 2. Taylor–Green decay ---------------------------------------------------------------------
def taylor_green(n, dim, plane, nu=0.01, t_end=2.0, depth_cells=2):
    """The vortex u_a = sin x_a cos x_b, u_b = -cos x_a sin x_b on [0, pi]^2 in the (a, b)
    plane (3D: extruded over depth_cells cells along the third axis), free-slip walls on its
    symmetry lines: exact, decaying as exp(-2 nu t).  Returns (max error, the fluid)."""
    a, b = plane
    upper, shape = [np.pi] * dim, [n] * dim
    if dim == 3:
        upper[3 - a - b], shape[3 - a - b] = 1.0, depth_cells
    grid = UniformGrid([0.0] * dim, upper, shape)
    fluid = NavierStokes(grid, 1.0, nu, walls=_walls(dim, FREE_SLIP))

    def exact(t):
        fields = []
        for c in range(dim):
            x = grid.face_coordinates(c)
            if c == a:
                fields.append(np.sin(x[a]) * np.cos(x[b]) * np.exp(-2 * nu * t))
            elif c == b:
                fields.append(-np.cos(x[a]) * np.sin(x[b]) * np.exp(-2 * nu * t))
            else:
                fields.append(np.zeros(grid.face_shape(c)))
        return fields

    for c, field in enumerate(exact(0.0)):
        fluid.velocity[c][...] = field
    energy0 = fluid.kinetic_energy()
    while fluid.time < t_end - 1e-12:
        fluid.step(min(fluid.stable_dt(0.4), t_end - fluid.time))
    error = max(np.abs(u - e).max() for u, e in zip(fluid.velocity, exact(fluid.time)))
    return error, fluid.kinetic_energy() / energy0 / np.exp(-4 * nu * fluid.time)


@pytest.mark.parametrize("dim, plane, grids", [(2, (0, 1), (16, 32, 64)), (3, (1, 2), (8, 16, 32))])
def test_taylor_green_decays_exactly_at_second_order(dim, plane, grids):
    """Measured max errors at t = 2 (nu = 0.01, Courant 0.4): 2D 4.6e-3, 1.0e-3, 1.5e-4
    (observed orders 2.2, 2.8: the limiter's clipping at the extrema shrinks faster than
    h^2); the 3D run is the same vortex in the (y, z) plane, extruded 2 cells along x.  The
    order is asserted >= 1.8 at each refinement, and the finest grid's kinetic energy against
    the exact exp(-4 nu t) to 1e-3."""
    errors, energy = [], []
    for n in grids:
        error, ratio = taylor_green(n, dim, plane)
        errors.append(error)
        energy.append(ratio)
    errors = np.array(errors)
    orders = np.log2(errors[:-1] / errors[1:])
    print(f"Taylor-Green {dim}D, grids {grids}: max errors {errors}, observed orders {orders}, "
          f"energy / exact {energy}")
    assert np.all(orders > 1.8)
    assert abs(energy[-1] - 1) < 1e-3


# ---- 3. continuity -------------------------------------------------------------------------------
@pytest.mark.parametrize("dim", [2, 3])
def test_continuity_with_a_moving_fraction_holds_to_round_off(dim):
    """A fluid-fraction hole (eps from 0.95 down to 0.6) circling through a lid-driven box; the total
    fluid volume is kept fixed after the first step (a closed box allows no other), so after
    every step (eps^{n+1} - eps^n)/dt + div(eps u) = 0 to the CG tolerance: CG stops at 1e-12
    of the source's L2 norm, which bounds the max-norm residual; measured <= 5e-11 of
    max|d eps/dt| (~1 1/s), most steps 1e-14; asserted < 1e-9 of it (margin for another CPU's
    iteration count; leaving d eps/dt out of the projection gives a residual ~ 1)."""
    shape = (24, 20) if dim == 2 else (16, 12, 10)
    grid = UniformGrid([0.0] * dim, [1.0, 0.8, 0.6][:dim], shape)
    fluid = NavierStokes(grid, 1000.0, 1e-3, walls={"top": "lid"}, lid_velocity=0.05)
    x = grid.cell_coordinates()

    def hole(t):
        centre = [0.5 + 0.2 * np.cos(3 * t), 0.4 + 0.1 * np.sin(3 * t), 0.3][:dim]
        return 0.95 - 0.35 * np.exp(-sum((x[a] - centre[a]) ** 2 for a in range(dim)) / 0.02)

    # the first step takes the fluid from eps == 1 to the hole: a change of volume no velocity
    # in a closed box can make; it is reported, not hidden in the velocity
    fluid.step(0.01, fraction=hole(0.0))
    volume = hole(0.0).mean()
    assert fluid.fraction_imbalance == pytest.approx((volume - 1) / 0.01, rel=1e-12)
    assert np.allclose(fluid.divergence(), fluid.fraction_imbalance, rtol=1e-9, atol=0)
    for _ in range(8):
        eps = hole(fluid.time + 0.01)
        eps += volume - eps.mean()
        before = fluid.fraction.copy()
        fluid.step(0.01, fraction=eps)
        rate = np.abs(fluid.fraction - before).max() / 0.01
        residual = np.abs(fluid.divergence()).max()
        print(f"{dim}D: max|d eps/dt| {rate:.3f} 1/s, continuity residual {residual:.1e} 1/s, "
              f"{fluid.poisson_iterations} CG iterations")
        assert fluid.poisson_iterations > 0
        assert residual < 1e-9 * rate


@pytest.mark.parametrize("dim", [2, 3])
def test_divergence_free_to_round_off_with_unit_fraction(dim):
    """eps == 1, no resistance: the DCT solve inverts the MAC Laplacian exactly, so
    max|div u| / (max|u| / h) is round-off (measured 1.2e-16 2D, 1.4e-16 3D; asserted < 1e-12)."""
    shape = (32, 24) if dim == 2 else (16, 12, 10)
    grid = UniformGrid([0.0] * dim, [1.0, 0.7, 0.5][:dim], shape)
    fluid = NavierStokes(grid, 1.0, 0.01, walls={"top": "lid"}, lid_velocity=1.0)
    for _ in range(20):
        fluid.step(fluid.stable_dt(0.5))
    scale = max(np.abs(u).max() for u in fluid.velocity) / min(grid.spacing)
    assert fluid.poisson_iterations == 0
    assert np.abs(fluid.divergence()).max() / scale < 1e-12


# ---- 4. a body force and the walls ---------------------------------------------------------------
@pytest.mark.parametrize("dim", [2, 3])
def test_uniform_force_in_a_closed_box_is_taken_by_the_walls(dim):
    """In a closed box the net momentum of an incompressible fluid is zero at all times (on
    the MAC grid exactly: sum_faces u_x = -sum_cells x div u, with no flux through the walls),
    so a uniform force f (N/m^3) is taken by the walls in full, through the pressure: the
    hand-computed answer is u = 0 and grad p = f on every interior face, the pressure drop
    across the box f (L - h) per unit wall area equal to the impulse rate on the interior
    faces, f (n - 1) h per unit area."""
    shape = (20, 16) if dim == 2 else (10, 8, 6)
    grid = UniformGrid([0.0] * dim, [0.4, 0.3, 0.2][:dim], shape)
    fluid = NavierStokes(grid, 1000.0, 1e-3)
    f = np.array([3.0, -2.0, 1.5][:dim])        # N/m^3
    force = tuple(np.full(grid.face_shape(a), f[a]) for a in range(dim))
    for _ in range(5):
        fluid.step(0.01, force=force)
    speed_scale = np.abs(f).max() * fluid.time / fluid.density
    for a in range(dim):
        assert np.abs(fluid.velocity[a]).max() < 1e-12 * speed_scale
        inner = tuple(slice(1, -1) if b == a else slice(None) for b in range(dim))
        assert np.allclose(fluid.pressure_gradient(a)[inner], f[a], rtol=1e-12, atol=0)
        drop = np.take(fluid.pressure, -1, axis=a) - np.take(fluid.pressure, 0, axis=a)
        assert np.allclose(drop, f[a] * (grid.shape[a] - 1) * grid.spacing[a], rtol=1e-12)
    assert np.abs(fluid.momentum()).max() < 1e-12 * speed_scale * fluid.density


def test_momentum_of_the_fluid_is_the_counterflow_of_the_moving_fraction():
    """With a moving fluid fraction the eps-weighted fluid momentum is not zero: summing
    continuity against x_a gives sum_faces rho eps_f u_a V = rho sum_cells x_a (d eps/dt) V,
    the displaced water flowing against the grains (hand-derived, exact on the MAC grid up to
    the CG tolerance: measured <= 1.7e-12 relative, asserted 1e-9).  A grain-like hole
    moving down at 0.05 m/s in a box with a body force on the fluid."""
    grid = UniformGrid((0.0, 0.0), (0.2, 0.3), (20, 30))
    fluid = NavierStokes(grid, 1000.0, 1e-3)
    x, y = grid.cell_coordinates()

    def hole(t):
        eps = 0.95 - 0.3 * np.exp(-((x - 0.1) ** 2 + (y - 0.2 + 0.05 * t) ** 2) / 2e-3)
        return eps + 0.9 - eps.mean()

    fluid.step(0.01, fraction=hole(0.0))
    force = (np.full(grid.face_shape(0), 2.0), np.full(grid.face_shape(1), -5.0))
    for _ in range(6):
        before = fluid.fraction.copy()
        fluid.step(0.01, fraction=hole(fluid.time + 0.01), force=force)
        rate = (fluid.fraction - before) / 0.01
        counterflow = [fluid.density * np.sum(c * rate) * grid.cell_volume for c in (x, y)]
        assert fluid.momentum()[1] > 0           # the hole moves down, the water up
        assert np.allclose(fluid.momentum(), counterflow, rtol=0, atol=1e-9 * abs(counterflow[1]))


# ---- 5. the implicit resistance ------------------------------------------------------------------
def discrete_vortex(grid):
    """The Taylor–Green field sampled on the faces of [0, pi]^2: divergence-free on the MAC
    grid exactly (sin(x + h/2) - sin(x - h/2) = 2 cos x sin(h/2))."""
    x0, y0 = grid.face_coordinates(0)
    x1, y1 = grid.face_coordinates(1)
    return np.sin(x0) * np.cos(y0), -np.cos(x1) * np.sin(y1)


@pytest.mark.parametrize("lam", [0.5, 1e9])
def test_resistance_is_backward_euler_and_never_limits_dt(lam):
    """From rest, one step with a uniform resistance beta (beta dt / rho = lam) towards a
    discretely divergence-free target U: the explicit terms vanish (u = 0), the projection
    does nothing (div U = 0), so u = lam / (1 + lam) U, the implicit-Euler factor: 1/3 of
    the way at lam = 0.5, all the way (to 1e-9) at lam = 1e9.  Then 20 more steps at the
    advective dt with the same lam stay on the target (a stiff beta does not limit dt)."""
    grid = UniformGrid((0.0, 0.0), (np.pi, np.pi), (24, 24))
    fluid = NavierStokes(grid, 1000.0, 1e-3, walls=_walls(2, FREE_SLIP))
    target = discrete_vortex(grid)
    dt = 0.05
    resistance = tuple(np.full(grid.face_shape(a), lam * fluid.density / dt) for a in range(2))
    fluid.step(dt, resistance=resistance, target=target)
    for u, t in zip(fluid.velocity, target):
        assert np.allclose(u, lam / (1 + lam) * t, rtol=1e-10, atol=1e-13)
    if lam > 1:
        assert fluid.stable_dt(0.5) > dt / 2     # the advective limit, beta plays no part
        for _ in range(20):
            dt = fluid.stable_dt(0.5)
            resistance = tuple(np.full(grid.face_shape(a), lam * fluid.density / dt)
                               for a in range(2))
            fluid.step(dt, resistance=resistance, target=target)
        for u, t in zip(fluid.velocity, target):
            assert np.abs(u - t).max() < 1e-7


def test_resistance_relaxes_geometrically():
    """n steps with beta dt / rho = lam towards a steady exact Navier–Stokes field: the slip
    shrinks by 1 / (1 + lam) per step, hand-computed u_n = U (1 - (1 + lam)^-n), while the
    inertia and the viscosity of the vortex only perturb it (the discrete advection of the
    vortex is not exactly a discrete gradient): measured 1.0e-5 of |U| after 6 steps at
    lam = 0.25, asserted 1e-4; an explicit resistance, U (1 - (1 - lam)^n), is 0.04 away."""
    grid = UniformGrid((0.0, 0.0), (np.pi, np.pi), (32, 32))
    fluid = NavierStokes(grid, 1.0, 1e-6, walls=_walls(2, FREE_SLIP))
    target, lam, dt = discrete_vortex(grid), 0.25, 0.01
    resistance = tuple(np.full(grid.face_shape(a), lam / dt) for a in range(2))
    for n in range(1, 7):
        fluid.step(dt, resistance=resistance, target=target)
        factor = 1 - (1 + lam) ** -n
        error = max(np.abs(u - factor * t).max() for u, t in zip(fluid.velocity, target))
        assert error < 1e-4


# ---- 6. checkpoints ------------------------------------------------------------------------------
@pytest.mark.parametrize("dim", [2, 3])
def test_restart_from_state_is_bit_for_bit(dim):
    """2N steps in one go equal N steps, to_state, a fresh solver, from_state, N steps: every
    array equal (the same machine and process, so equality is the claim), with a moving
    fraction, a force and a resistance, and a varying dt (the AB2 history is in the state)."""
    shape = (16, 12) if dim == 2 else (10, 8, 6)
    grid = UniformGrid([0.0] * dim, [0.2, 0.15, 0.1][:dim], shape)
    x = grid.cell_coordinates()

    def drive(fluid, steps):
        for _ in range(steps):
            t = fluid.time
            eps = 0.9 - 0.2 * np.exp(-sum((x[a] - 0.08 - 0.02 * np.sin(20 * t) * (a == 0)) ** 2
                                          for a in range(dim)) / 1e-3)
            eps += 0.85 - eps.mean()
            force = tuple(np.full(grid.face_shape(a), 10.0 * (a == 0)) for a in range(dim))
            beta = tuple(np.full(grid.face_shape(a), 50.0) for a in range(dim))
            target = tuple(np.full(grid.face_shape(a), -0.01 * (a == 1)) for a in range(dim))
            fluid.step(min(fluid.stable_dt(0.5), 0.004 + 0.001 * np.sin(t * 300)),
                       fraction=eps, force=force, resistance=beta, target=target)

    def new():
        return NavierStokes(grid, 1000.0, 1e-3, walls={"top": "lid"}, lid_velocity=0.02)

    straight = new()
    drive(straight, 12)
    first = new()
    drive(first, 6)
    state = first.to_state()
    resumed = new()
    resumed.from_state(state)
    drive(resumed, 6)
    assert straight.time == resumed.time
    for a in range(dim):
        assert np.array_equal(straight.velocity[a], resumed.velocity[a])
    assert np.array_equal(straight.pressure, resumed.pressure)
    assert np.array_equal(straight.fraction, resumed.fraction)
    assert np.array_equal(straight.divergence(), resumed.divergence())


# ---- bad input -----------------------------------------------------------------------------------
def test_bad_input_is_refused_naming_the_field():
    grid = UniformGrid((0.0, 0.0), (1.0, 1.0), (8, 8))
    with pytest.raises(ValueError, match="walls: unknown wall 'front' in 2D"):
        NavierStokes(grid, 1.0, 1.0, walls={"front": "no-slip"})
    with pytest.raises(ValueError, match="only the top wall can be the moving lid"):
        NavierStokes(grid, 1.0, 1.0, walls={"left": "lid"})
    with pytest.raises(ValueError, match="lid_velocity = 1.0 needs walls\\['top'\\] = 'lid'"):
        NavierStokes(grid, 1.0, 1.0, lid_velocity=1.0)
    with pytest.raises(ValueError, match="viscosity must be a positive number"):
        NavierStokes(grid, 1.0, 0.0)
    fluid = NavierStokes(grid, 1.0, 1.0)
    with pytest.raises(ValueError, match=r"fraction must lie in \(0, 1\]"):
        fluid.step(0.1, fraction=np.full(grid.shape, 1.5))
    with pytest.raises(ValueError, match=r"force\[1\] must have the face shape \(8, 9\)"):
        fluid.step(0.1, force=(np.zeros((9, 8)), np.zeros((8, 8))))
    with pytest.raises(ValueError, match="resistance must be non-negative"):
        fluid.step(0.1, resistance=(np.full((9, 8), -1.0), np.zeros((8, 9))))
    with pytest.raises(ValueError, match="target needs a resistance"):
        fluid.step(0.1, target=(np.zeros((9, 8)), np.zeros((8, 9))))
    with pytest.raises(ValueError, match="the state is of another grid"):
        NavierStokes(UniformGrid((0.0, 0.0), (1.0, 1.0), (8, 6)), 1.0, 1.0).from_state(fluid.to_state())
    assert fluid.time == 0.0 and not np.any(fluid.velocity[0])


def test_3d_extruded_cavity_equals_the_2d_cavity():
    """One implementation for both dimensions: the lid-driven cavity extruded over 3 cells in
    z with free-slip front and back walls stays exactly two-dimensional (w = 0, no z
    variation) and equals the 2D run, the lid and no-slip walls included (to 1e-12)."""
    flat = NavierStokes(UniformGrid((0.0, 0.0), (1.0, 1.0), (16, 16)), 1.0, 0.01,
                        walls={"top": "lid"}, lid_velocity=1.0)
    deep = NavierStokes(UniformGrid((0.0, 0.0, 0.0), (1.0, 1.0, 0.3), (16, 16, 3)), 1.0, 0.01,
                        walls={"top": "lid", "front": "free-slip", "back": "free-slip"},
                        lid_velocity=1.0)
    for _ in range(60):
        dt = flat.stable_dt(0.5)
        flat.step(dt)
        deep.step(dt)
    assert np.abs(flat.velocity[0]).max() > 0.1
    for a in range(2):
        for k in range(3):
            assert np.allclose(deep.velocity[a][:, :, k], flat.velocity[a], rtol=0, atol=1e-12)
    assert np.abs(deep.velocity[2]).max() < 1e-12
