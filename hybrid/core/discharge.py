"""A continuous discharge (case section [source]): grains enter through an opening at a set
mass rate for a set time, as tailings leave a pipe (issue 10, item 3; docs/discharge.md).

Every grain of the discharge exists from the start, *parked*: fixed, on a lattice far above
the scene (PARK_GAP above the opening, PARK_SPACING diameters apart, so that no two parked
grains share a pair-list cell; pairs of fixed grains are never listed), and outside the
force model's selection (its mobile rows).  Grain k (k = 0 .. N-1, in index order, so the
mobile grains stay the leading rows) is due at t_k = k m / rate, m its mass (kg): at the
first coupling boundary at or after t_k it is placed at random in the opening and made
mobile, moving down at the exit speed.  The mass delivered by a boundary t is then within
one grain's mass of rate x t (between rate t and rate t + m) while no grain waits.

The opening: a horizontal segment (2D; in 3D a disc of diameter ``width``) centred on
(x, z) at height ``height`` above the base's top (y = 0); a grain's centre is drawn
uniformly where the grain lies wholly inside it, at y = height.  A grain that overlaps a
grain already there in all PLACEMENT_TRIES candidates waits for the next boundary (the
later ones wait behind it): the rate is then lower than set, and the summary says by how
much.  The candidates of grain k's a-th attempt come from the generator seeded (seed, k, a),
so the source's whole state is the count entered and the current attempt (a resumed run
draws the same numbers).

Rate unit: kg/s of the grains' own mass, the sphere mass rho pi d^3 / 6 the DEM integrates,
in 2D as in 3D.  A 2D scene is a plane of spheres one diameter deep, so a 2D rate is also
"kg/s per d of depth" (divide by d for kg/s per metre of pipe width).

Outputs at every output sample (``rows``, discharge.csv): the mass delivered against the
set rate, the pile (grains touching something and slower than PILE_SPEED_FRACTION of the
lone grain's terminal speed): its height above the base (top of its highest grain) and its
radii holding all / 90 % of its grains, and the plume: the full width (twice the largest
horizontal distance from the opening's axis) of the grains not in the pile within
PLUME_BAND diameters of each of PLUME_LEVELS x the opening's height.
"""
from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from dem.grains import sphere_mass
from hybrid.core import results
from hybrid.core.metrics import pile_radii
from hybrid.forces.drag import terminal_resistance
from hybrid.forces.model import numbers_text, presets_with

#: height (m) of the parking lattice's lowest row above the opening
PARK_GAP = 1.0
#: distance between parked grains (grain diameters): several pair-list cells
PARK_SPACING = 10.0
#: random positions tried in the opening for a due grain at one coupling boundary
PLACEMENT_TRIES = 20
#: a grain is in the pile when it touches something and is slower than this fraction of the
#: lone grain's terminal speed
PILE_SPEED_FRACTION = 0.1
#: heights (fractions of the opening's height) at which the plume's width is measured
PLUME_LEVELS = (0.25, 0.5, 0.75)
#: half-thickness of the band around each level (grain diameters)
PLUME_BAND = 2.5

COLUMNS = ("time", "entered", "mass_delivered", "mass_set", "pile_grains", "pile_height",
           "pile_radius_all", "pile_radius_90",
           *(f"plume_width_{int(round(100 * f))}" for f in PLUME_LEVELS))


def active(case) -> bool:
    """Whether the case has a discharge ([source] rate > 0)."""
    return case.source.rate > 0


def disturbance_refusal(model: int, disturbance: str) -> str:
    """Why a source refuses a force model with a neighbour disturbance (the case's and the
    run's check say it alike), and the fix."""
    return (f"[source] with a neighbour disturbance (model {model}, disturbance "
            f"\"{disturbance}\"): the disturbance's sources are assembled for a fixed set of "
            f"grains, and a discharge adds grains. Set [run] model to one of "
            f"{numbers_text(presets_with(disturbed=False))} (or [force_model] disturbance = "
            f"\"none\").")


def grain_mass(case) -> float:
    """Mass (kg) of one grain of the case, the sphere rho pi d^3 / 6."""
    g = case.grains
    return float(sphere_mass(0.5 * g.diameter, g.density))


def grain_count(case) -> int:
    """Grains the source delivers: round(rate x duration / grain mass)."""
    s = case.source
    return int(round(s.rate * s.duration / grain_mass(case)))


def parking(count: int, diameter: float, height: float, x: float = 0.0, z: float = 0.0,
            dimension: int = 2) -> np.ndarray:
    """Parked positions (count, dimension) m: a square lattice in the x-y plane (at z) centred
    on x, PARK_SPACING diameters apart, its lowest row PARK_GAP above ``height``."""
    columns = max(1, int(math.ceil(math.sqrt(count))))
    k = np.arange(count)
    pitch = PARK_SPACING * diameter
    pos = np.zeros((count, dimension))
    pos[:, 0] = x + (k % columns - 0.5 * (columns - 1)) * pitch
    pos[:, 1] = height + PARK_GAP + (k // columns) * pitch
    if dimension == 3:
        pos[:, 2] = z
    return pos


def terminal_speed(forces, diameter: float, density: float, gravity: float,
                   dimension: int = 2) -> float:
    """Free-settling speed (m/s) of a lone grain under the force model of ``forces`` (a
    FluidForces): the drag law's terminal velocity at the solid fraction of a lone grain."""
    d = np.array([diameter])
    phi = forces.solid_fraction_rule.of(np.zeros((1, dimension)), d, np.ones(1, np.uint8))
    weight = (sphere_mass(0.5 * d, density) - forces.rho_f * np.pi / 6.0 * d ** 3) * gravity
    c = terminal_resistance(forces.model.drag, phi, d, weight, forces.rho_f, forces.mu,
                            forces.model.drag_weight)
    return float(weight[0] / c[0])


class Discharge:
    """The source of a case: which grains are in, when they entered, where; what it measured.

    count grains (indices 0 .. count-1 of the scene) of diameter (m) and mass (kg) enter at
    ``rate`` (kg/s) from t = 0 for ``duration`` (s) through the opening at ``centre`` (x, or
    (x, z) in 3D; m), ``height`` (m) above the base, ``width`` (m), moving down at
    ``exit_speed`` (m/s); ``seed`` seeds the positions; ``pile_speed`` (m/s): see COLUMNS.
    """

    def __init__(self, count, diameter, mass, rate, duration, centre, height, width,
                 exit_speed, seed, pile_speed):
        for name, value in (("rate", rate), ("duration", duration), ("height", height),
                            ("width", width)):
            if not value > 0:
                raise ValueError(f"[source] {name} = {value} must be positive")
        if width < diameter:
            raise ValueError(f"[source] width = {width} m is narrower than a grain ({diameter} m)")
        if exit_speed < 0:
            raise ValueError(f"[source] exit_speed = {exit_speed} m/s must be zero or positive")
        self.count, self.diameter, self.mass = int(count), float(diameter), float(mass)
        self.rate, self.duration = float(rate), float(duration)
        self.centre = np.atleast_1d(np.asarray(centre, dtype=np.float64))
        self.height, self.width = float(height), float(width)
        self.exit_speed, self.seed = float(exit_speed), int(seed)
        self.pile_speed = float(pile_speed)
        self.due = np.arange(self.count) * self.mass / self.rate    # t_k (s)
        self.entered = 0
        self.attempt = 0                 # failed placements of grain ``entered`` so far
        self.waits = 0                   # failed placements, all grains
        self.entry_time = np.full(self.count, np.nan)
        self.rows: list = []

    @classmethod
    def from_case(cls, case, forces, dimension: int = 2) -> "Discharge":
        """The case's [source] (checked by hybrid.core.case); exit_speed 0: the lone grain's
        terminal speed under the run's force model ``forces``."""
        s, g = case.source, case.grains
        v_t = terminal_speed(forces, g.diameter, g.density, case.scene.gravity,
                             dimension)
        centre = (s.x,) if dimension == 2 else (s.x, s.z)
        return cls(grain_count(case), g.diameter, grain_mass(case), s.rate, s.duration,
                   centre, s.height, s.width, s.exit_speed or v_t, s.seed,
                   PILE_SPEED_FRACTION * v_t)

    @property
    def waiting(self) -> int:
        """Grains not yet entered."""
        return self.count - self.entered

    # -- entry ----------------------------------------------------------------
    def _candidates(self, dimension: int) -> np.ndarray:
        """PLACEMENT_TRIES positions (tries, dimension) m for the current grain and attempt."""
        rng = np.random.default_rng((self.seed, self.entered, self.attempt))
        free = 0.5 * (self.width - self.diameter)           # centre's reach from the axis
        out = np.empty((PLACEMENT_TRIES, dimension))
        out[:, 1] = self.height
        if dimension == 2:
            out[:, 0] = self.centre[0] + free * rng.uniform(-1.0, 1.0, PLACEMENT_TRIES)
        else:                               # uniform on the disc of radius ``free``
            r = free * np.sqrt(rng.uniform(0.0, 1.0, PLACEMENT_TRIES))
            a = rng.uniform(0.0, 2.0 * np.pi, PLACEMENT_TRIES)
            out[:, 0] = self.centre[0] + r * np.cos(a)
            out[:, 2] = self.centre[1] + r * np.sin(a)
        return out

    def enter(self, grains, time: float, dt: float) -> int:
        """Make mobile, in the opening, every grain due by ``time`` (s; within 1e-9 dt, for
        the rounding of step x dt) that can
        be placed there without overlapping a mobile grain; the first that cannot waits (with
        those behind it).  Returns the number entered now.  The caller rebuilds the pair
        list and sets the new grains' forces (SceneRun._take_up)."""
        start = self.entered
        dim = grains.pos.shape[1]
        while self.entered < self.count and self.due[self.entered] <= time + 1e-9 * dt:
            k = self.entered
            reach = grains.radius[:k] + 0.5 * self.diameter
            close = np.abs(grains.pos[:k, 1] - self.height) < reach
            near, reach = grains.pos[:k][close], reach[close]
            cand = self._candidates(dim)
            gap2 = np.sum((cand[:, None, :] - near[None, :, :]) ** 2, axis=2) - reach[None, :] ** 2
            free = np.flatnonzero(np.all(gap2 >= 0.0, axis=1))
            if len(free) == 0:
                self.attempt += 1
                self.waits += 1
                break
            grains.pos[k] = cand[free[0]]
            grains.vel[k] = 0.0
            grains.vel[k, 1] = -self.exit_speed
            grains.omega[k] = 0.0
            grains.fixed[k] = 0
            self.entry_time[k] = time
            self.entered += 1
            self.attempt = 0
        return self.entered - start

    # -- what it measures -----------------------------------------------------
    def sample(self, sim) -> None:
        """One row of COLUMNS for the state of ``sim`` (time s, masses kg, lengths m)."""
        g = sim.grains
        n = self.entered
        pos, vel = g.pos[:n], g.vel[:n]
        speed = np.sqrt(np.sum(vel ** 2, axis=1))
        pile = (sim.n_contacts[:n] > 0) & (speed < self.pile_speed)
        horizontal = pos[:, ::2]                # x in 2D; x and z in 3D
        if np.any(pile):
            top = float(np.max(pos[pile, 1] + g.radius[:n][pile]))
            r = pile_radii(pos[pile])           # the run's own radii, 2D or 3D
            radii = [r["radius_all"], r["radius_90"]]
        else:
            top, radii = 0.0, [0.0, 0.0]
        off_axis = np.sqrt(np.sum((horizontal - self.centre) ** 2, axis=1))
        widths = []
        for f in PLUME_LEVELS:
            band = ~pile & (np.abs(pos[:, 1] - f * self.height) < PLUME_BAND * self.diameter)
            widths.append(2.0 * float(off_axis[band].max()) if np.any(band) else math.nan)
        t = sim.time
        self.rows.append((t, n, n * self.mass, self.rate * min(t, self.duration),
                          int(pile.sum()), top, *radii, *widths))

    def series(self) -> np.ndarray:
        return np.array(self.rows, dtype=np.float64).reshape(-1, len(COLUMNS))

    def mobile_steps(self, step: int, dt: float) -> int:
        """Grain-steps of the entered grains by time step ``step`` of ``dt`` (s): each
        grain's steps since its entry (its entry time is a step boundary)."""
        entered = self.entry_time[:self.entered]
        return int(np.sum(step - np.rint(entered / dt).astype(np.int64)))

    def report(self, time: float) -> dict:
        """summary.json "source" at ``time`` (s): what was set and what was delivered;
        rate_delivered: the mass entered before min(time, duration), over that time."""
        entered = self.entry_time[:self.entered]
        late = entered - self.due[:self.entered]
        span = min(time, self.duration)
        in_time = int(np.sum(entered < span))
        return {"rate_set": self.rate, "duration": self.duration, "grains": self.count,
                "grain_mass": self.mass, "entered": self.entered,
                "mass_delivered": self.entered * self.mass,
                "rate_delivered": in_time * self.mass / span if span > 0 else None,
                "exit_speed": self.exit_speed, "waits": self.waits,
                "late_max": float(late.max()) if len(late) else 0.0,
                "last_entry": float(entered.max()) if len(entered) else None}

    @staticmethod
    def shortfall(report: dict) -> str:
        """What a report() with waits says: the rate was lower than set, and the fix."""
        return (f"the source's opening was full {report['waits']} times: grains entered up to "
                f"{1e3 * report['late_max']:.3g} ms late, {report['rate_delivered']:.3g} kg/s "
                f"delivered of the {report['rate_set']:.3g} kg/s set; widen [source] width or "
                f"raise exit_speed")

    def to_state(self) -> dict:
        return {"entered": self.entered, "attempt": self.attempt, "waits": self.waits,
                "entry_time": self.entry_time, "rows": self.series()}

    def from_state(self, state: dict) -> None:
        self.entered, self.attempt, self.waits = state["entered"], state["attempt"], state["waits"]
        self.entry_time = np.array(state["entry_time"], dtype=np.float64)
        self.rows = [tuple(r) for r in np.asarray(state["rows"]).tolist()]

    # -- files ----------------------------------------------------------------
    def write(self, csv: Path, png: Path, write_text) -> list[Path]:
        """The table ``csv`` and the figure ``png`` (pile height and radii, the plume's widths,
        mass delivered against the set rate, in time; a run folder's discharge.csv and
        discharge.png, hybrid.core.layout); write_text(path, text) writes a file atomically."""
        s = self.series()
        text = io.StringIO()
        np.savetxt(text, s, delimiter=",", header=",".join(COLUMNS), comments="", fmt="%.9g")
        write_text(Path(csv), text.getvalue())
        return [Path(csv), self._figure(s, Path(png))]

    def _figure(self, s: np.ndarray, path: Path) -> Path:
        import matplotlib  # matplotlib: ~1.6 s to import, only figures need it
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt  # matplotlib: ~1.6 s to import, only figures need it

        col = {c: s[:, i] for i, c in enumerate(COLUMNS)}
        fig, (a, p, b) = plt.subplots(1, 3, figsize=(15, 4))
        t = col["time"]
        a.plot(t, 1e3 * col["pile_height"], label="pile height")
        a.plot(t, 1e3 * col["pile_radius_all"], label="pile radius (all)")
        a.plot(t, 1e3 * col["pile_radius_90"], label="pile radius (90 %)")
        a.set_xlabel("t (s)")
        a.set_ylabel("mm")
        a.legend()
        a.set_title("the pile's growth")
        for f in PLUME_LEVELS:
            name = f"plume_width_{int(round(100 * f))}"
            p.plot(t, 1e3 * col[name], ".", ms=2,
                   label=f"at {100 * f:.0f} % of the opening's height")
        p.set_xlabel("t (s)")
        p.set_ylabel("mm")
        p.legend()
        p.set_title("the plume's width")
        b.plot(t, 1e3 * col["mass_delivered"], label="delivered")
        b.plot(t, 1e3 * col["mass_set"], "--", label="set rate x t")
        b.set_xlabel("t (s)")
        b.set_ylabel("mass (g)")
        b.legend()
        b.set_title(f"mass delivered ({self.rate:g} kg/s for {self.duration:g} s)")
        fig.tight_layout()
        results.write_atomic(path, lambda fh: fig.savefig(fh, dpi=100, format="png"))
        plt.close(fig)
        return path
