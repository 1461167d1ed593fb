"""Reading the frames of a results folder (RESULTS/frames/, written by hybrid.core.runner).

* ``base.npz``: base_pos (m, D) m, base_radius (m,) m, the fixed base grains;
* ``grains_XXXXXX.npz``: time (s), pos (n, D) m, vel (n, D) m/s, omega rad/s ((n,) about z
  in 2D, (n, 3) in 3D), radius (n,) m, solid_fraction (n,), fluid_velocity (n, D) m/s, drag
  (n, D) N (the force on each grain by the fluid), contacts (n,) (contacts per grain, walls
  included), and the
  contact network: contact_pairs (k, 2) grain ids (0..n-1 the mobile grains, n..n+m-1 the
  base grains in the order of base.npz), contact_normal_force (k,) N (eq. 1, positive pushes
  the two grains apart);
* ``fluid_XXXXXX.npz`` (only when the resolved reference fluid ran): time, x_range,
  y_range, shape (nx, ny), u (nx+1, ny), v (nx, ny+1), p (nx, ny) on the MAC grid of
  ``fluid_ref.grid``.

D = pos.shape[1] is the scene's dimension, 2 or 3 (the frame stores nothing else of it).
Optional arrays (fluid_velocity and drag without a fluid model; omega and the contact
network in frames written before they were added) are left out of what the loaders
return.  Every reader checks shapes and raises ValueError naming the file.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from hybrid.core.layout import RunFolder
from hybrid.core.results import FRAME_FORMAT
from hybrid.core.results import load_npz as load_data_file

GRAIN_VECTORS = ("vel", "fluid_velocity", "drag")
GRAIN_SCALARS = ("omega", "radius", "solid_fraction", "contacts")
#: the dimensions a scene may have (D = pos.shape[1])
DIMENSIONS = (2, 3)
#: the arrays of a frame's contact network (both or neither)
CONTACT_KEYS = ("contact_pairs", "contact_normal_force")


def side_view(pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(x-y positions (k, 2), drawing order) of points pos (k, D) seen from the side: a 2D
    scene as it is, in stored order; a 3D one projected along z, drawn from far (low z) to
    near (high z), so that the grains nearer a viewer on the +z side cover those behind."""
    pos = np.asarray(pos, dtype=float)
    if pos.shape[1] == 2:
        return pos, np.arange(len(pos))
    return pos[:, :2], np.argsort(pos[:, 2], kind="stable")


def find_frames(results_dir) -> tuple[Path, dict[int, Path], dict[int, Path]]:
    """(frames folder, {index: grains npz}, {index: fluid npz}); ValueError if there are none."""
    results = Path(results_dir)
    frames = RunFolder(results).frames
    if not results.is_dir():
        raise ValueError(f"results folder {results} does not exist")
    if not frames.is_dir():
        raise ValueError(f"results folder {results} has no {frames.name}/ folder (expected "
                         f"{RunFolder(results).grains_frame(0)}, ...): was the run written "
                         f"with frame output?")
    grains, fluid = {}, {}
    for f in frames.iterdir():
        m = RunFolder.FRAME_NAME.match(f.name)
        if m:
            (grains if m.group(1) == "grains" else fluid)[int(m.group(2))] = f
    if not grains:
        raise ValueError(f"{frames} holds no grain frames "
                         f"({RunFolder.GRAINS_FRAME.format(0)}, ...)")
    return frames, dict(sorted(grains.items())), dict(sorted(fluid.items()))


def load_npz(path: Path) -> dict:
    """The arrays of one frame file (never unpickled); a damaged, truncated or foreign file
    raises hybrid.core.results.DataFileError naming it."""
    arrays, _meta = load_data_file(
        path, FRAME_FORMAT, "hybrid frame file",
        f"Run the case again (hybrid run CASE --out {Path(path).parent.parent} --overwrite) to "
        f"write its frames anew, or remove the file.", require_meta=False)
    return arrays


def points(a, path: Path, key: str) -> np.ndarray:
    """``a`` as float points (k, D), D in DIMENSIONS; ValueError naming ``path`` and ``key``."""
    a = np.asarray(a, dtype=float)
    if a.ndim == 1 and a.size == 0:
        return a.reshape(0, 2)
    if a.ndim != 2 or a.shape[1] not in DIMENSIONS:
        raise ValueError(f"{path}: '{key}' has shape {a.shape}, expected (k, 2) or (k, 3) "
                         f"points")
    return a


def load_base(frames: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """(base_pos (m, D) m, base_radius (m,) m) of frames/base.npz, or None without it."""
    path = Path(frames) / RunFolder.BASE_FRAME
    if not path.exists():
        return None
    b = load_npz(path)
    if "base_pos" not in b or "base_radius" not in b:
        raise ValueError(f"{path} lacks base_pos or base_radius")
    pos = points(b["base_pos"], path, "base_pos")
    radius = np.asarray(b["base_radius"], dtype=float).reshape(-1)
    if radius.shape != (len(pos),):
        raise ValueError(f"{path}: base_radius has shape {radius.shape}, expected "
                         f"({len(pos)},) like base_pos")
    return pos, radius


def load_grains(path: Path) -> dict:
    """One grains frame as float/int arrays, shapes checked; missing optional arrays left out."""
    d = load_npz(path)
    for key in ("time", "pos", "radius"):
        if key not in d:
            raise ValueError(f"grain frame {path} lacks '{key}'")
    pos = points(d["pos"], f"grain frame {path}", "pos")
    n, dim = pos.shape
    out = {"time": float(d["time"]), "pos": pos}
    for key in GRAIN_VECTORS:
        if key in d:
            a = np.asarray(d[key], dtype=float)
            if a.shape != (n, dim):
                raise ValueError(f"grain frame {path}: '{key}' has shape {a.shape}, "
                                 f"expected ({n}, {dim}) like pos")
            out[key] = a
    for key in GRAIN_SCALARS:
        if key in d:
            a = np.asarray(d[key])
            want = (n, 3) if key == "omega" and dim == 3 else (n,)
            if a.shape != want:
                raise ValueError(f"grain frame {path}: '{key}' has shape {a.shape}, "
                                 f"expected {want} like pos ({n}, {dim})")
            out[key] = a.astype(np.int64 if key == "contacts" else float)
    present = [key for key in CONTACT_KEYS if key in d]
    if present and len(present) != len(CONTACT_KEYS):
        raise ValueError(f"grain frame {path} has '{present[0]}' without "
                         f"'{(set(CONTACT_KEYS) - set(present)).pop()}'")
    if present:
        pairs = np.asarray(d["contact_pairs"]).reshape(-1, 2)
        force = np.asarray(d["contact_normal_force"], dtype=float)
        if pairs.dtype.kind not in "iu" or force.shape != (len(pairs),):
            raise ValueError(f"grain frame {path}: 'contact_pairs' ({pairs.dtype}, shape "
                             f"{pairs.shape}) must be integers of shape (k, 2) and "
                             f"'contact_normal_force' (shape {force.shape}) of shape (k,)")
        out["contact_pairs"], out["contact_normal_force"] = pairs.astype(np.int64), force
    return out


def load_fluid(path: Path) -> dict:
    """One fluid frame, shapes checked against (nx, ny)."""
    d = load_npz(path)
    for key in ("time", "x_range", "y_range", "shape", "u", "v", "p"):
        if key not in d:
            raise ValueError(f"fluid frame {path} lacks '{key}'")
    nx, ny = (int(s) for s in d["shape"])
    want = {"u": (nx + 1, ny), "v": (nx, ny + 1), "p": (nx, ny)}
    for key, shape in want.items():
        if d[key].shape != shape:
            raise ValueError(f"fluid frame {path}: '{key}' has shape {d[key].shape}, expected "
                             f"{shape} for a grid of shape ({nx}, {ny})")
    return {"time": float(d["time"]), "x_range": np.asarray(d["x_range"], dtype=float),
            "y_range": np.asarray(d["y_range"], dtype=float), "nx": nx, "ny": ny,
            "u": np.asarray(d["u"], dtype=float), "v": np.asarray(d["v"], dtype=float),
            "p": np.asarray(d["p"], dtype=float)}
