"""Engine behaviour at the edge of its pair-list rule.

The pair list is rebuilt when a grain could move more than skin/2; a step is only taken when
sqrt(d2max) + 2 dt |v|max <= skin/2 right after a rebuild.  A grain faster than skin / (4 dt)
therefore can never step.  Independent number: free flight, x(t) = x0 + v t exactly.
"""
import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent("""
    import numpy as np
    from dem import Grains, Material, Simulation
    # d = 1 mm, default skin 0.4 r = 0.2 mm; dt = 1e-4 s is allowed for E = 1e4 Pa (T_R ~ 1.3 ms).
    # 1.2 m/s is e.g. a soft grain falling in the Stokes regime: 2 dt v = 0.24 mm > skin/2 = 0.1 mm.
    g = Grains.create([[0.0, 0.0]], 5e-4, 2400.0, vel=[[0.0, -1.2]])
    sim = Simulation(g, Material(1e4, 0.3, 0.5, 0.5), 1e-4, gravity=(0.0, 0.0))
    sim.run(10)
    print(repr(float(g.pos[0, 1])), sim.step)
""")


#: the subprocess imports numba and loads (or compiles) the engine's kernels first: 20 s was
#: too short in a fresh clone on a loaded 2-core machine (timed out; 2 s when run alone)
LIVELOCK_SECONDS = 120


def test_fast_grain_does_not_hang_the_engine():
    """A lone grain at 1.2 m/s with dt = 1e-4 s (accepted by the time-step check) must either
    advance (ten steps of free flight: y = -1.2 m/s x 1 ms = -1.2e-3 m) or stop with an error,
    not loop for ever.  Measured with this code: no progress in 20 s (livelock in
    Simulation._advance: advance() returns 0 steps after every rebuild)."""
    try:
        proc = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                              timeout=LIVELOCK_SECONDS)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"Simulation.run(10) did not return within {LIVELOCK_SECONDS} s: the engine "
                             "rebuilds the pair list for ever when 2 dt |v| > skin/2") from None
    if proc.returncode == 0:
        y, steps = proc.stdout.split()
        assert int(steps) == 10
        assert abs(float(y) + 1.2e-3) < 1e-15
    else:
        assert proc.stderr.strip(), "failed without a message"
