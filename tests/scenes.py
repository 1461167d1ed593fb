"""Small scenes the tests share: each a case file's [grains], [scene] and [preparation]
sections, to which a test appends the [run] (and other) sections it needs.

TINY_POUR: 10 grains poured into a 3 mm container, released 5 mm above the base.
LATTICE_40: 40 grains on a hex lattice (no pour: the bed is the same for every seed),
falling 1 cm onto a base of width ``{base_width}`` m (a template: .format it).
SOFT_RUN: the [run] of the soft scenes (E = 3e5 Pa lets dt be 5e-5 s), a template of
``{model}`` and ``{t_end}``.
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
