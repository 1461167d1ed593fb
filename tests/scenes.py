"""Small scenes the tests share: each a case file's [grains], [scene] and [preparation]
sections, to which a test appends the [run] (and other) sections it needs.

TINY_POUR: 10 grains poured into a 3 mm container, released 5 mm above the base.
LATTICE_40: 40 grains on a hex lattice (no pour: the bed is the same for every seed),
falling 1 cm onto a base of width ``{base_width}`` m (a template: .format it).
SOFT_RUN: the [run] of the soft scenes (E = 3e5 Pa lets dt be 5e-5 s), a template of
``{model}`` and ``{t_end}``.
SOFT_LATTICE: ``{count}`` grains on a lattice falling 3 mm onto a 30 mm base in ``{dimension}``
dimensions, the soft material (a template; 0.1-2 s a run).
TINY_REFERENCE: 10 grains and a coarse resolved fluid, a whole case (~1 s a command).
hydrodynamic_terminal_speed: the independent hand solution of eqs. 6-9 for one grain.
"""

SOFT_LATTICE = """
[grains]
count = {count}
youngs_modulus = 3.0e5
[scene]
dimension = {dimension}
release_height = 0.003
base_width = 0.03
[preparation]
method = "lattice"
container_width = 0.004
"""

TINY_POUR = """
[grains]
count = 10
[scene]
release_height = 0.005
base_width = 0.03
[preparation]
container_width = 0.003
container_height = 0.012
wall_grain_count = 2
compression_force = 0.002
"""

LATTICE_40 = """
[grains]
count = 40
youngs_modulus = 3.0e5
[scene]
release_height = 0.01
base_width = {base_width}
[preparation]
method = "lattice"
container_width = 0.005
"""

SOFT_RUN = """
[run]
model = {model}
dt = 5.0e-5
t_end = {t_end}
output_interval = 4.0e-3
frame_interval = 2.0e-2
"""

#: ten grains falling 5 mm for 0.02 s in water (Re ~ 120) with a coarse resolved fluid of 3 mm
#: cells (~1 s a command): the report folders' and the Navier-Stokes charts' scene
TINY_REFERENCE = """
[grains]
count = 10
youngs_modulus = 3.0e5
[scene]
release_height = 0.005
base_width = 0.03
[preparation]
method = "lattice"
container_width = 0.004
[run]
dt = 5.0e-5
t_end = 0.02
frame_interval = 0.01
[reference]
cell_size = 3.0e-3
height = 0.02
"""


def hydrodynamic_terminal_speed(phi: float, rho_p: float = 2400.0, rho_f: float = 1030.0,
                                mu: float = 1.08e-3, d: float = 1.0e-3, g: float = 9.81) -> float:
    """One grain's terminal speed (m/s) under eqs. 6-9 as printed (C_d = 0.63 + 4.8 / sqrt(Re),
    Di Felice's eps^-beta at solid fraction phi, log10), solved here by brentq, independently of
    hybrid's drag code; the paper's grains and water by default (SI)."""
    import math

    from scipy.optimize import brentq
    weight = (rho_p - rho_f) * math.pi / 6.0 * d ** 3 * g

    def excess(v):
        re = rho_f * d * v / mu
        cd = 0.63 + 4.8 / math.sqrt(re)
        beta = 3.7 - 0.65 * math.exp(-0.5 * (1.5 - math.log10(re)) ** 2)
        return 0.5 * cd * rho_f * math.pi * d ** 2 / 4.0 * (1.0 - phi) ** -beta * v * v - weight
    return brentq(excess, 1e-9, 10.0, xtol=1e-14)
