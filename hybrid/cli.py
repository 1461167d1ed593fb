"""Command line: ``hybrid run``, ``advise``, ``cloud``, ``compare``, ``study``, ``sweep``, ``pareto``, ``stability``, ``export``, ``render``, ``prepare``, ``models``."""
from __future__ import annotations

import argparse
import contextlib
import json
import logging
import os
import signal
import sys
import time
import traceback
from pathlib import Path


def _terminate(signum, _frame):
    """SIGTERM outside a run stops the command as Ctrl-C does."""
    raise KeyboardInterrupt(signal.Signals(signum).name)


#: started as the program (the ``hybrid`` entry point or ``python -m hybrid.cli``), not
#: imported: then SIGINT or SIGTERM while numpy, numba and scipy load (~1-2 s) is noted, not
#: raised inside an import (where it becomes an ImportError or is swallowed), and ends the
#: command with a line and exit 130 once they have loaded
_PROGRAM = __name__ == "__main__" or Path(sys.argv[0]).name == "hybrid"
_startup_signals: list[int] = []
if _PROGRAM:
    _startup_handlers = {s: signal.signal(s, lambda signum, _f: _startup_signals.append(signum))
                         for s in (signal.SIGINT, signal.SIGTERM)}

from dem.timestep import TimeStepError                                 # noqa: E402
from hybrid import __version__                                         # noqa: E402
from hybrid.core import case as casefile                               # noqa: E402
from hybrid.core import cloud_model, discharge, paper, results         # noqa: E402
from hybrid.core.layout import (RENDER_EXAMPLE, RENDER_SUFFIX, CloudFolder, CompareFolder,  # noqa: E402
                                ParetoFolder, RunFolder, StabilityFolder, StudyFolder, SweepFolder,
                                crash_report, default_out, sweep_out)
from hybrid.core.memory import check_fits                              # noqa: E402
from hybrid.core.observers.checkpoint import CHECKPOINT_INTERVAL, FIRST_CHECKPOINT  # noqa: E402
from hybrid.core.observers.progress import PROGRESS, STATUS_LINE       # noqa: E402
from hybrid.core.reference_checks import check_reference              # noqa: E402
from hybrid.core.runner import SceneRun, _jsonable, continue_run      # noqa: E402
from hybrid.core.scene import (_cached_bed, bed_path, check_time_step_of,  # noqa: E402
                               load_or_prepare_bed, make_bed)
from hybrid.core.stability import StabilityRefused                     # noqa: E402
from hybrid.core.status import FINISHED, Status                        # noqa: E402
from hybrid.errors import DataFileError, ResultsWriteError            # noqa: E402
from hybrid.forces import PRESETS, numbers_text                        # noqa: E402
from hybrid.forces.from_case import force_model                        # noqa: E402

if _PROGRAM:
    for _s, _h in _startup_handlers.items():
        signal.signal(_s, _h)
    if _startup_signals:
        print(f"\n{signal.Signals(_startup_signals[0]).name} while hybrid was starting; nothing "
              f"was done", file=sys.stderr)
        raise SystemExit(130)


#: what ``hybrid --help`` says first (plain text: argparse prints it as it is)
DESCRIPTION = ("hybrid: sediment grains falling through still water, a DEM with the fluid force "
               "models of Wang, Ho-Minh & Tan (2016) and resolved-fluid references. "
               "'hybrid COMMAND --help' describes each command; the README and docs/ the rest.")
#: --model auto: run the configuration hybrid advise picks.
AUTO = "auto"
#: every preset (paper Table 2), as --models writes them
ALL_MODELS = ",".join(map(str, PRESETS))

#: exit codes (docs/formats.md): a run that settled or reached t_end; bad input or an
#: unreadable file; a run that failed or crashed; results that could not be written (disk
#: full, no permission); stopped by SIGINT or SIGTERM (resumable where a checkpoint was written)
EXIT_OK, EXIT_USER_ERROR, EXIT_RUN_FAILED, EXIT_WRITE_FAILED, EXIT_INTERRUPTED = 0, 2, 3, 4, 130
#: the signals that stop a run at its next output boundary
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopSignals:
    """While active, SIGINT and SIGTERM set ``requested`` (the signal's name) instead of
    interrupting: the run stops at its next output boundary and checkpoints there
    (hybrid.core.observers.stops.StopRequest).  A repeated signal only says that the run is stopping.
    The handler writes to the stderr descriptor directly, never through sys.stderr's buffer,
    which the interrupted code may be writing to."""

    def __init__(self):
        self.requested = None
        self._previous = {}

    def _handle(self, signum, _frame) -> None:
        name = signal.Signals(signum).name
        if self.requested is None:
            self.requested = name
            note = (f"\n{name}: stopping at the next output boundary and writing a checkpoint "
                    f"(milliseconds of simulated work; the run can be resumed)\n")
        else:
            note = (f"\n{name} again: already stopping, the checkpoint is being written; "
                    f"please wait (SIGKILL would lose the work since the last checkpoint)\n")
        os.write(sys.stderr.fileno(), note.encode())

    def __enter__(self) -> "StopSignals":
        self._previous = {s: signal.signal(s, self._handle) for s in STOP_SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)


def _bed(case, case_path: Path, regenerate: bool = False):
    """The case's bed (hybrid.core.scene.load_or_prepare_bed, progress on stderr), with SIGINT and
    SIGTERM only noted while it is prepared: the pour asks between its 2 ms steps and ends
    with a KeyboardInterrupt there, or right after if the signal came later.  (Raised by the
    signal itself, a KeyboardInterrupt that lands in numba compiling a kernel of the pour can
    be lost, and the pour then ran on to the end.)"""
    noted: list[int] = []
    previous = {s: signal.signal(s, lambda signum, _f: noted.append(signum)) for s in STOP_SIGNALS}
    try:
        bed = load_or_prepare_bed(case, case_path.parent, regenerate, progress=_progress,
                                  stop=lambda: bool(noted))
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    if noted:
        raise KeyboardInterrupt(signal.Signals(noted[0]).name)
    return bed


def _interrupted(exc: BaseException) -> bool:
    """A KeyboardInterrupt (Ctrl-C, or SIGTERM through _terminate), or an error it caused: a
    KeyboardInterrupt raised while numba's compiled code calls back into Python comes out of
    the kernel as a SystemError whose cause is the interrupt."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _input_error(exc: BaseException) -> BaseException | None:
    """The user error (a CaseError, OptionError, TimeStepError or unreadable data file) that
    caused ``exc``, where one is in its chain of causes; None if none is: then it is a bug."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, (casefile.CaseError, TimeStepError, DataFileError)):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def _progress(msg: str) -> None:
    print(f"[prepare] {msg}", file=sys.stderr, flush=True)


def _bed_to_check(case, case_path: Path):
    """--check: the case's bed without preparing or writing one: the cached bed, a lattice
    (built, it costs nothing) or a [source]'s parking places; None if a pour is not cached yet
    (then the checks that need the bed run when it is prepared, before the run)."""
    if discharge.active(case):
        return load_or_prepare_bed(case, case_path.parent)      # no bed: nothing prepared
    if case.preparation.method == "lattice":
        return make_bed(case)
    try:
        return _cached_bed(bed_path(case, case_path.parent), case.grains.count,
                           case.scene.dimension)
    except (OSError, results.DataFileError):
        return None


def _checks_passed(args, case=None, bed=None, reference: bool = False) -> int:
    """--check: the up-front checks of the command passed (the bed-dependent ones too where
    the bed is at hand); say so and stop before any work (exit 0)."""
    if reference and bed is not None and not discharge.active(case):   # a source: no bed
        check_reference(case, bed)
    note = ("" if case is None or bed is not None or discharge.active(case) else
            " (the bed is not prepared yet: its checks run when it is, before the run)")
    print(f"checks passed: hybrid {args.command} {args.case or args.resume} would start{note}")
    return EXIT_OK


def _load(args) -> casefile.Case:
    """The validated case of ``args.case`` with --seed, --model and --t-end applied (each
    checked as the case file's value is, the option named in the message)."""
    case = casefile.load(args.case)
    if getattr(args, "seed", None) is not None:
        case = case.replace({"preparation": {"seed": args.seed}}, "--seed")
    if getattr(args, "model", None) not in (None, AUTO):
        case = case.replace({"run": {"model": args.model}}, "--model")
    if getattr(args, "t_end", None) is not None:
        case = case.replace({"run": {"t_end": args.t_end}}, "--t-end")
    check_time_step_of(case)
    return case


def _with_seed(case, seed: int) -> casefile.Case:
    """``case`` with [preparation] seed = ``seed``."""
    return case.replace({"preparation": {"seed": seed}})


def _fits(case, models=(), disturbed: bool = False, reference: bool = False,
          processes: int = 1, reference_run: bool = False) -> None:
    """Refuse (hybrid.core.memory.MemoryRefused, exit 2) a command whose runs will not fit the
    memory available, before anything is allocated; ``models``: the presets it runs (one with
    the Stokeslet disturbance needs W), ``disturbed``: it runs one whatever the models;
    ``reference_run``: a single run with --fluid reference, which 3D allows with the
    Navier-Stokes physics (the comparisons built on the reference stay 2D)."""
    if reference_run and case.scene.dimension == 3:
        from hybrid.core.ns_reference import check_case, choose_physics  # py-pde: slow to import
        if choose_physics(case)[0] == "stokes":
            raise casefile.CaseError(
                "[reference] physics = \"stokes\" in a 3D scene: the Stokes/Brinkman reference "
                "is 2D only; set physics = \"navier-stokes\" (or \"auto\")")
        check_case(case)
    elif reference and case.scene.dimension != 2:
        raise casefile.CaseError(
            f"[scene] dimension = {case.scene.dimension}: hybrid compare and "
            f"--model auto need a 2D scene (their per-grain comparison with the reference is "
            f"2D, and in 3D the Navier-Stokes reference alone takes ~500 CPU s to settling); "
            f"run the 3D reference on its own with `hybrid run CASE --fluid reference` beside "
            f"`hybrid run CASE --model N` (1-6) and compare their summaries")
    disturbed = disturbed or any(force_model(case, m).disturbance is not None for m in models)
    check_fits(case, disturbed, reference, processes)


def _stokes_why(case) -> str:
    from hybrid.core.ns_reference import choose_physics  # py-pde: slow to import
    return choose_physics(case)[1]


#: run options that would change what a resumed run is: the checkpoint fixes them
_FIXED_BY_CHECKPOINT = (("case", "a case file"), ("model", "--model"), ("seed", "--seed"),
                        ("tolerance", "--tolerance"), ("out", "--out"))


def _refuse_with_resume(args) -> None:
    """--resume continues the run its checkpoint holds: options that would make it another
    run are refused, not ignored (--t-end extends it; --quiet, --vtk and
    --checkpoint-interval apply)."""
    given = [flag for name, flag in _FIXED_BY_CHECKPOINT if getattr(args, name, None) is not None]
    if args.fluid != "model":
        given.append("--fluid")
    if args.overwrite:
        given.append("--overwrite")
    if given:
        raise casefile.OptionError(
            f"--resume continues the run saved in {args.resume} with the case, model, bed and "
            f"fluid it was started with; {', '.join(given)} cannot change that. Drop "
            f"{'it' if len(given) == 1 else 'them'}, or start a new run into a new folder "
            f"(--t-end, --quiet, --vtk and --checkpoint-interval do apply to a resumed run).")


def _extend(run, t_end: float) -> None:
    """Move a resumed run's end to ``t_end`` (s), checked like the case file's [run] t_end."""
    checked = run.case.replace({"run": {"t_end": t_end}}, "--t-end")
    if t_end < run.sim.time:
        raise casefile.OptionError(f"--t-end {t_end:g} s is before the resumed run's time "
                                   f"t = {run.sim.time:.4f} s; give a later end or drop --t-end")
    run.case = checked
    run.t_end = t_end
    run.n_end = int(round(t_end / run.sim.dt))
    if run.status == "t_end":
        run.message = f"reached t_end = {t_end:g} s before the pile settled"


def cmd_run(args) -> int:
    if args.resume:
        _refuse_with_resume(args)
        out = Path(args.resume)
        run = SceneRun.resume(out)
        if args.t_end is not None:
            _extend(run, args.t_end)
        if args.check:
            return _checks_passed(args)
        print(f"resuming {out} at t = {run.sim.time:.4f} s (until t_end = {run.t_end:g} s)",
              file=sys.stderr)
        return _run_to_end(run, out, args)
    if args.case is None:
        raise casefile.OptionError("hybrid run needs a case file (e.g. cases/paper.toml) or "
                                   "--resume RESULTS_DIR")
    case = _load(args)
    case_path = Path(args.case)
    if args.tolerance is not None and args.model != AUTO:
        raise casefile.OptionError("--tolerance applies only with --model auto (the tolerance "
                                   "of the advised configuration); add --model auto or drop it")
    auto = args.model == AUTO                 # advise: the fullest model and the reference
    _fits(case, [case.run.model], disturbed=auto,
          reference=auto or args.fluid == "reference",
          reference_run=not auto and args.fluid == "reference")
    tag = "-reference" if args.fluid == "reference" else ""
    name = "auto" if auto else f"model{case.run.model}"
    out = Path(args.out) if args.out else default_out(case_path, f"{name}{tag}")
    RunFolder(out).check_claim(args.overwrite, resumable=True)  # refused before the bed, claimed after it
    if args.check:
        return _checks_passed(args, case, _bed_to_check(case, case_path),
                              reference=args.fluid == "reference")
    try:
        bed = _bed(case, case_path)
    except BaseException as exc:
        if not _interrupted(exc):
            raise
        print("\ninterrupted during the bed preparation; the bed was not cached and no run "
              "started: run the same command again to prepare it anew", file=sys.stderr)
        return EXIT_INTERRUPTED
    folder = RunFolder(out).claim(args.overwrite, resumable=True)
    out = folder.path
    try:
        advice = None
        if args.model == AUTO:
            case, advice, reused = _advised(case, bed, case_path, args)
        run = SceneRun(case, bed, case_name=case_path.stem, fluid=args.fluid)
        _preflight(run.preflight)
        if args.fluid == "reference":
            dist = run.forces.model.disturbance
            physics = getattr(dist, "why", None)
            print(f"reference fluid: {dist.describe()}; "
                  + (f"Navier-Stokes because {physics}" if physics is not None
                     else "Stokes/Brinkman because " + _stokes_why(case)), file=sys.stderr)
        from hybrid.post.report import run_label  # start-up: only a run loads it
        print(f"running {case_path} with {run_label(case)}; results in {out}/",
              file=sys.stderr)
        code = _run_to_end(run, out, args)
    except BaseException as exc:
        if not _interrupted(exc) or folder.checkpoint.is_file():
            raise
        return _released(folder)
    if advice:
        from hybrid.studies import advise  # start-up: only this command loads it
        advise.record_choice(out, advice, reused)
    return code


def _released(folder: RunFolder) -> int:
    """A new run stopped before its first checkpoint (Ctrl-C while it was built, or inside
    its first intervals): nothing of it can be resumed, so its folder is given back
    (RunFolder.release) and the same command starts it again."""
    folder.release()
    print(f"\ninterrupted before the run's first checkpoint: nothing was kept, and "
          f"{folder.path} is free again; run the same command to start the run anew",
          file=sys.stderr)
    return EXIT_INTERRUPTED


def _run_to_end(run, out: Path, args) -> int:
    """Continue ``run`` into ``out`` with SIGINT/SIGTERM stopping it at an output boundary."""
    checkpoint = RunFolder(out).checkpoint
    try:
        with StopSignals() as stop:           # also while the outputs are written
            result = continue_run(run, out, show_progress=not args.quiet,
                                  checkpoint_every=args.checkpoint_interval, stop_request=stop)
            if result.summary["status"] == Status.INTERRUPTED and not checkpoint.is_file():
                return _released(RunFolder(out))
            return _finish_run(result, out, args.vtk)
    except ResultsWriteError as exc:
        kept = (f"the last checkpoint, {checkpoint}, is intact: free space and continue "
                f"with hybrid run --resume {out}" if checkpoint.is_file() else
                "no checkpoint was written yet: free space and run the case again")
        print(f"error: {exc} (an earlier version of it, if any, is intact); {kept}",
              file=sys.stderr)
        return EXIT_WRITE_FAILED


def _advised(case, bed, case_path: Path, args):
    """--model auto: the advised configuration (hybrid advise, cached), said on stderr."""
    from hybrid.studies import advise  # start-up: only --model auto loads it
    say = (lambda msg: None) if args.quiet else (
        lambda msg: print(f"[advise] {msg}", file=sys.stderr, flush=True))
    tol = advise.DEFAULT_TOLERANCE if args.tolerance is None else args.tolerance
    case, advice, reused = advise.advised_case(case, bed, case_path, tol, say)
    ch = advice["chosen"]
    print(f"--model auto chose {ch['label']} (tolerance {100 * advice['tolerance']:g} %, error "
          f"{100 * ch['error']:.2g} % against the reference, "
          f"{'cached in' if reused else 'advice written to'} {advise.default_dir(case_path)}/)",
          file=sys.stderr)
    return case, advice, reused


def _model_option(text: str):
    """--model: a preset number (PRESETS) or "auto" (argparse reports anything else, exit code 2)."""
    if text == AUTO:
        return AUTO
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is neither a model number {numbers_text()} (paper Table "
                                         f"2) nor 'auto' (the configuration hybrid advise picks)")


def _seconds_option(flag: str, example: float):
    """An argparse type: a positive, finite number of seconds for ``flag``."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = float("nan")
        if not 0 < value < float("inf"):
            raise argparse.ArgumentTypeError(f"{text!r} is not a positive number of seconds; "
                                             f"e.g. {flag} {example:g}")
        return value
    return parse


def _path_option(text: str) -> str:
    """A path option (--out, --resume): not empty (an empty --out once meant the default)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("the path is empty: give a folder or file name, or "
                                         "leave the option out for the default")
    return text


def _png_option(text: str) -> str:
    """render --out: a new or existing .png file (not a folder)."""
    path = Path(_path_option(text))
    if path.suffix.lower() != RENDER_SUFFIX:
        raise argparse.ArgumentTypeError(f"{text!r} must name a .png file, e.g. "
                                         f"--out {path.with_suffix(RENDER_SUFFIX).name}")
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a folder; name a .png file in it, e.g. "
                                         f"--out {path / RENDER_EXAMPLE}")
    return text


def _tolerance_option(text: str) -> float:
    from hybrid.studies import advise  # start-up: only --tolerance loads it
    try:
        return advise.parse_tolerance(text)
    except casefile.CaseError as exc:
        raise argparse.ArgumentTypeError(str(exc))


def cmd_advise(args) -> int:
    from hybrid.studies import advise, advise_report  # start-up: only this command loads it
    case = _load(args)
    three_d = case.scene.dimension == 3        # the dimension only: no pilots
    if not three_d:
        _fits(case, disturbed=True, reference=True)  # it runs the fullest model and the reference
    case_path = Path(args.case)
    if args.check:
        return _checks_passed(args, case, _bed_to_check(case, case_path))
    bed = _bed(case, case_path)
    out = Path(args.out) if args.out else advise.default_dir(case_path)
    say = (lambda msg: None) if args.quiet else (
        lambda msg: print(f"[advise] {msg}", file=sys.stderr, flush=True))
    tol = advise.DEFAULT_TOLERANCE if args.tolerance is None else args.tolerance
    advice = (advise.advise_3d(case, bed, tol) if three_d else
              advise.advise(case, bed, tol, say))
    paths = advise.write(advice, out, case, case_path.stem)
    print(advise_report.text(advice | {"case": case_path.stem}))
    print(f"\nadvice: {', '.join(str(p) for p in paths)}")
    return 0


def cmd_cloud(args) -> int:
    case = _load(args)
    try:
        cloud_model.check_cloud(case)
    except cloud_model.NoCloud as exc:
        raise casefile.CaseError(f"hybrid cloud models a released cloud, and {exc}; give a case "
                                 f"with a prepared bed of grains, e.g. cases/paper.toml") from None
    case_path = Path(args.case)
    if args.check:
        return _checks_passed(args, case, _bed_to_check(case, case_path))
    out = _claim_report_folder(args, case_path, "cloud", CloudFolder)
    bed = _bed(case, case_path)
    pred = cloud_model.predict(case, bed)
    beside = {name: {k: paper.values(name)[k] for k in ("T1", "radius_all", "radius_90")}
              for name in ("experiment", case.run.model)}
    results.write_text(CloudFolder(out).summary, json.dumps(_jsonable(
        pred | {"case": case_path.stem, "command": "hybrid cloud",
                "experiment": beside["experiment"],
                "paper": beside[case.run.model] | {"model": case.run.model}}),
        indent=2))
    print(cloud_model.report_text(pred, case, case_path.stem))
    print(f"\nresults: {CloudFolder(out).summary}")
    return 0


def _preflight(report: dict | None) -> None:
    """Print the pre-run stability check's warnings; refuse (exit 2) on its refusals."""
    if report is None:
        return
    for f in report["findings"]:
        if f["severity"] == "warn":
            print(f"warning: {f['message']}", file=sys.stderr)
    refused = [f["message"] for f in report["findings"] if f["severity"] == "refuse"]
    if refused:
        raise StabilityRefused(" ".join(refused) + " The pre-run stability check refuses this "
                               "case (docs/stability.md; hybrid stability CASE maps it).")


def _finish_run(result, out: Path, vtk: bool = False) -> int:
    from hybrid.post.figures import run_figures, run_label  # matplotlib: slow to import
    from hybrid.post.report import summary_table  # start-up: only a run loads it
    print(summary_table(result.summary, run_label(out)))
    code = EXIT_OK
    try:
        written = run_figures(out)
        if written:
            print(f"figures: {', '.join(p.name for p in written)}")
    except OSError as exc:            # a full disk: the results above are written, say so
        print(f"error: figures not written ({exc}); free space and run hybrid run --resume "
              f"{out} to write them", file=sys.stderr)
        code = EXIT_WRITE_FAILED
    except Exception as exc:          # a plot must not turn a finished run into a crash
        print(f"warning: figures not written ({type(exc).__name__}: {exc})", file=sys.stderr)
    if vtk:
        from hybrid.post import vtk_export  # start-up: only --vtk loads it
        info = vtk_export.export(out)
        print(f"VTK: {info['grains_pvd']} (open in ParaView)")
    status = result.summary["status"]
    ok = status in FINISHED
    print(f"\nresults: {out}/ ({RunFolder.listing(status)})")
    if status == Status.INTERRUPTED:
        print(f"continue with: hybrid run --resume {out}")
        return EXIT_INTERRUPTED
    return code if ok else EXIT_RUN_FAILED


def _model_list(text: str) -> list[int]:
    items = [m.strip() for m in text.split(",")]
    if not any(items):
        raise casefile.OptionError(f"--models names no model; e.g. --models {ALL_MODELS}")
    try:
        models = [int(m) for m in items]
    except ValueError:
        raise casefile.OptionError(f"--models {text!r} must be model numbers separated by single "
                                   f"commas, e.g. --models 1,4,6")
    for m in models:
        if m not in PRESETS:
            raise casefile.OptionError(f"--models: model {m} is not in {numbers_text()} (paper Table 2)")
    if len(set(models)) != len(models):
        raise casefile.OptionError(f"--models {text!r} names a model twice; name each once")
    return models


def _claim_report_folder(args, case_path: Path, tag: str, kind) -> Path:
    """--out (default results/<case>-<tag>) for hybrid study, compare or cloud (``kind``, a
    hybrid.core.layout folder class), claimed before any work as hybrid run claims its folder:
    new, empty, free, or an earlier one with --overwrite."""
    out = Path(args.out) if args.out else default_out(case_path, tag)
    return kind(out).claim(args.overwrite).path


def cmd_study(args) -> int:
    from hybrid.studies.study import run_study  # matplotlib: slow to import
    case = _load(args)
    models = _model_list(args.models)
    _fits(case, models)
    case_path = Path(args.case)
    if args.seeds is not None:
        return _seed_study(args, case, models, case_path)
    if args.workers is not None or args.scheduler is not None:
        raise casefile.CaseError("--workers and --scheduler apply only with --seeds K (the "
                                 "study over K beds, on Dask); add --seeds or drop them")
    if args.check:
        return _checks_passed(args, case, _bed_to_check(case, case_path))
    out = _claim_report_folder(args, case_path, "study", StudyFolder)
    bed = _bed(case, case_path)
    print(f"study of {case_path}, models {','.join(map(str, models))}; results in {out}/",
          file=sys.stderr)
    report = run_study(case, bed, out, models=models, t_end=args.t_end,
                       show_progress=not args.quiet, case_name=case_path.stem)
    folder = StudyFolder(out)
    print(folder.report.read_text())
    print(f"report: {folder.report}, {folder.REPORT_DATA}, {folder.fig5.name}, "
          f"{folder.fig6.name}; runs in {folder.run('<N>')}/")
    ok = all(r["status"] in FINISHED for r in report["runs"].values())
    return 0 if ok else 3


def cmd_sweep(args) -> int:
    from hybrid.studies.cluster import dask_executor  # start-up: only this command loads it
    from hybrid.studies.sweep import load as load_sweep  # start-up: only this command loads it
    from hybrid.studies.sweep_report import run_sweep  # start-up: only this command loads it
    sweep = load_sweep(args.case)
    if args.check:
        return _checks_passed(args)
    out = Path(args.out) if args.out else sweep_out(sweep.name)
    folder = SweepFolder(out)
    say = (lambda msg: None) if args.quiet else (
        lambda msg: print(f"[sweep] {msg}", file=sys.stderr, flush=True))
    runs = len(sweep.points()) * len(sweep.seeds)
    where = args.scheduler or "a local Dask cluster"
    print(f"sweep {args.case}: {runs} runs ({len(sweep.points())} points x {len(sweep.seeds)} "
          f"seeds) on {where}; results in {out}/", file=sys.stderr)
    try:
        with dask_executor(args.scheduler, args.workers) as (executor, workers):
            report = run_sweep(sweep, out, executor, workers, args.overwrite, say,
                               args.extend)
    except KeyboardInterrupt:
        print(f"\ninterrupted; the finished runs are kept in {folder.runs}/: the same command "
              f"continues from them", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(folder.report.read_text())
    print(f"table: {folder.table}; report: {folder.report}; plots: "
          f"{', '.join(report['figures']) or 'none'}")
    return EXIT_OK if not report["failed"] else EXIT_RUN_FAILED


def _seed_study(args, case, models, case_path: Path) -> int:
    """hybrid study --seeds K: Tables 3-5, mean +- sd over beds 1..K, on Dask (hybrid sweep)."""
    from hybrid.studies.cluster import dask_executor  # start-up: only this command loads it
    from hybrid.studies.study import run_seed_study, seeds_sweep  # matplotlib: slow to import
    if args.seed is not None:
        raise casefile.CaseError("--seed names one bed, --seeds K the beds 1..K: give one of them")
    sweep = seeds_sweep(case, case_path, models, args.seeds)
    if args.check:
        return _checks_passed(args)
    out = Path(args.out) if args.out else default_out(case_path, "study-seeds")
    folder = SweepFolder(out)
    print(f"study of {case_path}, models {','.join(map(str, models))}, beds 1-{args.seeds}; "
          f"results in {out}/", file=sys.stderr)
    say = (lambda msg: None) if args.quiet else (
        lambda msg: print(f"[study] {msg}", file=sys.stderr, flush=True))
    try:
        with dask_executor(args.scheduler, args.workers) as (executor, workers):
            report = run_seed_study(sweep, out, executor, workers, args.overwrite, say)
    except KeyboardInterrupt:
        print(f"\ninterrupted; the finished runs are kept in {folder.runs}/: the same command "
              f"continues from them", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(folder.report.read_text())
    print(f"report: {folder.report}, {folder.REPORT_DATA}, {folder.TABLE}; runs in {folder.runs}/")
    ok = all(not x["failed"] for x in report["runs"].values())
    return EXIT_OK if ok else EXIT_RUN_FAILED


def cmd_compare(args) -> int:
    from hybrid.studies.compare import run_compare  # start-up: only this command loads it
    if not args.reference:
        raise casefile.OptionError("hybrid compare needs --reference (the resolved fluid to "
                                   "compare against); e.g. hybrid compare cases/quick.toml "
                                   "--reference")
    case = _load(args)
    models = _model_list(args.models)
    _fits(case, models + [case.run.model], reference=True)
    case_path = Path(args.case)
    if args.check:
        return _checks_passed(args, case, _bed_to_check(case, case_path), reference=True)
    out = _claim_report_folder(args, case_path, "compare", CompareFolder)
    bed = _bed(case, case_path)
    report = run_compare(case, bed, models, out, args.snapshot_interval,
                         show_progress=not args.quiet, case_name=case_path.stem)
    folder = CompareFolder(out)
    print(folder.report.read_text())
    print(f"report: {folder.report}, {folder.REPORT_DATA}, {folder.CHART}")
    return 0 if report["outcomes"]["reference"]["status"] in FINISHED else 3


def cmd_pareto(args) -> int:
    from hybrid.studies.pareto import (GRID, QUICK_GRID, check_options,  # start-up: only this
                                       check_reference_beds, run_pareto)  # command loads it
    check_options(args.seeds, args.workers)
    case = _load(args)
    _fits(case, disturbed=True, processes=args.workers or os.cpu_count() or 1)
    case_path = Path(args.case)
    if args.check:
        beds = {seed: _bed_to_check(_with_seed(case, seed), case_path)
                for seed in range(1, args.seeds + 1)}
        check_reference_beds(case, QUICK_GRID if args.quick else GRID, beds)
        return _checks_passed(args, case, beds[1])
    tag = "pareto-quick" if args.quick else "pareto"
    out = Path(args.out) if args.out else default_out(case_path, tag)
    folder = ParetoFolder(out)
    print(f"speed-accuracy chart of {case_path}, seeds 1-{args.seeds}; results in {out}/",
          file=sys.stderr)
    say = (lambda msg: None) if args.quiet else (
        lambda msg: print(f"[pareto] {msg}", file=sys.stderr, flush=True))
    try:
        report = run_pareto(case, case_path.parent, out, seeds=args.seeds,
                            grid=QUICK_GRID if args.quick else GRID, case_name=case_path.stem,
                            workers=args.workers, progress=say)
    except KeyboardInterrupt:
        print(f"\ninterrupted; the finished runs are kept in {folder.runs}/: "
              f"the same command continues from them", file=sys.stderr)
        return 130
    text = folder.report.read_text()
    print(text.split("## Configurations")[0].rstrip())
    print(f"\nchart: {folder.chart}, {folder.QUANTITIES}, {folder.TABLE}, {folder.DATA}, {folder.REPORT} "
          f"({report['wall_seconds']:.0f} s)")
    return 0


def cmd_stability(args) -> int:
    from hybrid.studies.stability_map import measure_map, write_map  # start-up: this command only
    case = _load(args)
    _fits(case, disturbed=True)
    case_path = Path(args.case)
    if args.check:
        return _checks_passed(args, case, _bed_to_check(case, case_path))
    bed = _bed(case, case_path)
    out = Path(args.out) if args.out else default_out(case_path, "stability")
    print(f"stability map of {case_path}{' (quick)' if args.quick else ''}; results in {out}/",
          file=sys.stderr)
    result = measure_map(case, bed, quick=args.quick, progress=lambda msg: print(
        f"[stability] {msg}", file=sys.stderr, flush=True))
    paths = write_map(result, out, case_path.stem)
    print(StabilityFolder(out).report.read_text().split("## The lattice map")[0].rstrip())
    print(f"\nmap: {', '.join(str(p) for p in paths)} ({result['seconds']:.0f} s)")
    return 0


def cmd_export(args) -> int:
    from hybrid.post import vtk_export  # start-up: only this command loads it
    try:
        info = vtk_export.export(args.results)
    except casefile.CaseError:
        raise
    except ValueError as exc:
        raise casefile.OptionError(str(exc))
    print(f"wrote {info['grains_frames']} grain frames ({info['n_grains']} grains)"
          + (f", {info['fluid_frames']} fluid frames {info['fluid_shape']}" if info["fluid_frames"] else "")
          + f" to {info['vtk_dir']}/; open {info['grains_pvd']} in ParaView (see docs/vtk.md)")
    return 0


def cmd_render(args) -> int:
    from hybrid.post import render  # start-up: only this command loads it
    try:
        out = render.render(args.results, args.frames, args.field, args.out)
    except casefile.CaseError:
        raise
    except ValueError as exc:
        raise casefile.OptionError(str(exc))
    print(f"wrote {out}")
    return 0


def cmd_prepare(args) -> int:
    """Prepare and cache the case's bed; a case with a [source] has none (its grains enter
    through the opening as the run goes): say so, prepare and write nothing, exit 0."""
    case = _load(args)
    if discharge.active(case):
        print(f"{args.case} has a [source]: its {case.grains.count} grains enter through "
              f"the opening during the run, so there is no bed to prepare; nothing was written "
              f"(hybrid run {args.case} starts the discharge)")
        return 0
    _fits(case)
    if args.check:
        return _checks_passed(args)
    pos = _bed(case, Path(args.case), regenerate=True)
    print(f"prepared bed of {len(pos)} grains: {bed_path(case, Path(args.case).parent)}")
    return 0


def cmd_models(_args) -> int:
    case = casefile.validate({})
    for k in PRESETS:
        print(f"model {k}: {force_model(case, k).describe()}")
    print("\nregistered laws (case-file names; docs/decisions.md, Registries):")
    for (section, key), names in casefile.law_choices().items():
        print(f"  [{section}] {key}: {', '.join(names)}")
    return 0


def cmd_keys(args) -> int:
    """Every case key (or one section's): default, unit, what it must be, its help; with
    --markdown the text of docs/case_keys.md."""
    print(casefile.keys_markdown() if args.markdown else casefile.keys_text(args.section),
          end="" if args.markdown else "\n")
    return 0


#: --help of the options that stand for a case key: the key's declaration (hybrid.core.case.SCHEMA)
_T_END_HELP = casefile.option_help("run", "t_end")
_SEED_HELP = casefile.option_help("preparation", "seed")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="hybrid", description=DESCRIPTION)
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}",
                   help="print the version of hybrid and exit")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run one scene with one force model")
    r.add_argument("case", nargs="?", help="case file (TOML), e.g. cases/paper.toml")
    r.add_argument("--resume", metavar="RESULTS_DIR", type=_path_option,
                   help="continue the checkpointed run in this results folder")
    r.add_argument("--model", type=_model_option,
                   help=f"force model {numbers_text()} (paper Table 2), or 'auto': the configuration hybrid "
                        "advise picks (docs/advise.md)")
    r.add_argument("--tolerance", type=_tolerance_option,
                   help="with --model auto: the advice's tolerance, e.g. 5%% (the default)")
    r.add_argument("--out", type=_path_option, help="results folder (default results/<case>-model<N>); a new or "
                                 "empty folder, or a results folder with --overwrite")
    r.add_argument("--overwrite", action="store_true",
                   help="replace the results of an earlier run in the results folder (only the "
                        "files hybrid wrote are removed)")
    r.add_argument("--checkpoint-interval",
                   type=_seconds_option("--checkpoint-interval", CHECKPOINT_INTERVAL),
                   default=CHECKPOINT_INTERVAL, dest="checkpoint_interval", metavar="SECONDS",
                   help=f"wall time between checkpoints (default {CHECKPOINT_INTERVAL:g} s; the "
                        f"first after {FIRST_CHECKPOINT:g} s at most): what a kill can lose")
    r.add_argument("--t-end", type=float, dest="t_end", help=_T_END_HELP)
    r.add_argument("--seed", type=int, help=_SEED_HELP)
    r.add_argument("--quiet", action="store_true", help="no progress lines")
    r.add_argument("--vtk", action="store_true", help="also write VTK files (hybrid export)")
    r.add_argument("--fluid", choices=("model", "reference"), default="model",
                   help="'reference': two-way coupled with the resolved 2D fluid instead of the "
                        "model's disturbance")
    r.set_defaults(func=cmd_run)
    c = sub.add_parser("compare", help="cheap models against the resolved reference fluid")
    c.add_argument("case", help="case file (TOML), e.g. cases/paper.toml")
    c.add_argument("--reference", action="store_true", help="compare against the resolved fluid")
    c.add_argument("--models", default="1,4,6", help="cheap models to compare (default 1,4,6)")
    c.add_argument("--out", type=_path_option, help="report folder (default results/<case>-compare); a new or "
                                 "empty folder, or an earlier report folder with --overwrite")
    c.add_argument("--overwrite", action="store_true",
                   help="replace an earlier comparison in --out (only hybrid's files are removed)")
    c.add_argument("--t-end", type=float, dest="t_end", help=_T_END_HELP)
    c.add_argument("--seed", type=int, help=_SEED_HELP)
    c.add_argument("--snapshot-interval", type=_seconds_option("--snapshot-interval", 0.02),
                   default=0.02, dest="snapshot_interval",
                   help="time between comparison snapshots (s)")
    c.add_argument("--quiet", action="store_true", help="no progress lines")
    c.set_defaults(func=cmd_compare)
    st = sub.add_parser("study", help="all preset force models from one bed, beside the paper "
                                      "(Tables 3-5, Figs. 5-6)")
    st.add_argument("case", help="case file (TOML), e.g. cases/paper.toml")
    st.add_argument("--models", default=ALL_MODELS, help=f"models to run (default {ALL_MODELS})")
    st.add_argument("--out", type=_path_option, help="report folder (default results/<case>-study); a new or "
                                  "empty folder, or an earlier report folder with --overwrite")
    st.add_argument("--overwrite", action="store_true",
                    help="replace an earlier study in --out (only hybrid's files are removed)")
    st.add_argument("--t-end", type=float, dest="t_end", help=_T_END_HELP)
    st.add_argument("--seed", type=int, help=_SEED_HELP)
    st.add_argument("--quiet", action="store_true", help="no progress lines")
    st.add_argument("--seeds", type=int, metavar="K",
                    help="Tables 3-5 as mean +- sd over the beds of seeds 1..K, run on Dask as "
                         "hybrid sweep does (docs/sweep.md); the same command again continues")
    st.add_argument("--workers", type=int, help="with --seeds: local cluster's worker processes")
    st.add_argument("--scheduler", metavar="ADDRESS", help="with --seeds: a running Dask scheduler")
    st.set_defaults(func=cmd_study)
    sw = sub.add_parser("sweep", help="a grid or ensemble of runs over case keys and seeds, on "
                                      "Dask, in one table (docs/sweep.md)")
    sw.add_argument("case", metavar="SWEEP", help="sweep file (TOML), e.g. cases/sweep_quick.toml")
    sw.add_argument("--scheduler", metavar="ADDRESS",
                    help="a running Dask scheduler, e.g. tcp://127.0.0.1:8786 (default: a "
                         "local cluster of one worker process per core)")
    sw.add_argument("--workers", type=int,
                    help="worker processes of the local cluster (default: the machine's cores)")
    sw.add_argument("--out", help="sweep folder (default results/<sweep>); the same command "
                                  "again continues it")
    sw.add_argument("--overwrite", action="store_true",
                    help="replace the results folder of another sweep or run")
    sw.add_argument("--extend", action="store_true",
                    help="continue in the folder of another sweep (e.g. this file with more "
                         "values or seeds): its finished runs this sweep also has are reused")
    sw.add_argument("--quiet", action="store_true", help="no progress lines")
    sw.set_defaults(func=cmd_sweep)
    pa = sub.add_parser("pareto", help="speed-accuracy chart over configurations (cost against "
                                       "error, Pareto front; docs/pareto.md)")
    pa.add_argument("case", help="case file (TOML), e.g. cases/paper.toml")
    pa.add_argument("--seeds", type=int, default=5, help="prepared beds, seeds 1..K (default 5)")
    pa.add_argument("--out", type=_path_option, help="chart folder (default results/<case>-pareto)")
    pa.add_argument("--quick", action="store_true", help="a tiny grid, for trying the command")
    pa.add_argument("--workers", type=int, help="worker processes (default: the machine's cores)")
    pa.add_argument("--quiet", action="store_true", help="no progress lines")
    pa.set_defaults(func=cmd_pareto)
    sb = sub.add_parser("stability", help="stability map: where each method fails, measured, "
                                          "beside the predicted boundary (docs/stability.md)")
    sb.add_argument("case", help="case file (TOML), e.g. cases/paper.toml")
    sb.add_argument("--out", type=_path_option, help="map folder (default results/<case>-stability)")
    sb.add_argument("--quick", action="store_true", help="a few cells (< 1 min)")
    sb.set_defaults(func=cmd_stability)
    q = sub.add_parser("prepare", help="(re)generate and cache the prepared bed of a case")
    q.add_argument("case", help="case file (TOML), e.g. cases/paper.toml")
    q.add_argument("--seed", type=int, help=_SEED_HELP)
    q.set_defaults(func=cmd_prepare)
    e = sub.add_parser("export", help="write VTK files of a results folder for ParaView")
    e.add_argument("results", help="results folder (holding frames/)")
    e.set_defaults(func=cmd_export)
    v = sub.add_parser("render", help="PNG of chosen frames, grains coloured by a field")
    v.add_argument("results", help="results folder (holding frames/)")
    v.add_argument("--frames", default="0,-1", help="frame numbers, e.g. 0,10,20 (-1: last)")
    v.add_argument("--field", default="speed",
                   choices=("speed", "vel_y", "solid_fraction", "contacts", "fluid_speed"),
                   help="what colours the grains (default speed; vel_y: the vertical velocity, "
                        "fluid_speed: the fluid speed each grain sees)")
    v.add_argument("--out", type=_png_option,
                   help=f"PNG path (default RESULTS/{RunFolder.RENDER.format('<field>')})")
    v.set_defaults(func=cmd_render)
    ad = sub.add_parser("advise", help="the cheapest force-model configuration within a "
                                       "tolerance of the fullest one, and whether the scene "
                                       "needs 3D (a 3D case: the dimension only; docs/advise.md)")
    ad.add_argument("case", help="case file (TOML), e.g. cases/paper.toml")
    ad.add_argument("--tolerance", type=_tolerance_option,
                    help="relative tolerance on the outcomes, e.g. 5%% (the default) or 0.1")
    ad.add_argument("--out", type=_path_option, help="advice folder (default results/<case>-advice)")
    ad.add_argument("--seed", type=int, help=_SEED_HELP)
    ad.add_argument("--quiet", action="store_true", help="no progress lines")
    ad.set_defaults(func=cmd_advise)
    cl = sub.add_parser("cloud", help="the cloud as one entraining thermal (Morton, Taylor & "
                                      "Turner 1956; Bush et al. 2003): T1 and the radius at the "
                                      "base in milliseconds (docs/cloud_model.md)")
    cl.add_argument("case", help="case file (TOML), e.g. cases/experiment3d.toml")
    cl.add_argument("--out", type=_path_option, help="results folder (default "
                    "results/<case>-cloud); a new or empty folder, or an earlier one with "
                    "--overwrite")
    cl.add_argument("--overwrite", action="store_true",
                    help="replace an earlier cloud prediction in --out")
    cl.add_argument("--seed", type=int, help=_SEED_HELP)
    cl.set_defaults(func=cmd_cloud)

    for command in (r, c, st, sw, pa, sb, q, ad, cl):
        command.add_argument("--check", action="store_true",
                             help="only the checks done before any work (the case, the options, "
                                  "memory, the cached bed against the resolved fluid): exit 0 if "
                                  "the command would start; nothing is prepared, run or written "
                                  "(the run's stability preflight, seconds to a minute, is left "
                                  "to the run)")
    m = sub.add_parser("models", help="list the preset force models (paper Table 2) and the "
                                      "registered laws of each part")
    m.set_defaults(func=cmd_models)
    k = sub.add_parser("keys", help="list the case-file keys: default, unit, allowed values, "
                                    "meaning (docs/case_keys.md)")
    k.add_argument("section", nargs="?", help="only this section, e.g. grains")
    k.add_argument("--markdown", action="store_true",
                   help="print docs/case_keys.md (the same table as Markdown)")
    k.set_defaults(func=cmd_keys)
    return p


#: the packages whose log the CLI shows (warnings and up; and all of PROGRESS)
LOGGED_PACKAGES = ("hybrid", "dem", "fluid_ref")


class Console(logging.Handler):
    """The library's log on stderr, as bare messages: warnings and errors of LOGGED_PACKAGES
    and the progress lines of hybrid.core.observers.progress.PROGRESS.  On a terminal the run's
    status line (records with STATUS_LINE) is rewritten in place and ended by its "final"
    record."""

    def __init__(self):
        super().__init__()
        self.line_open = False

    def filter(self, record) -> bool:
        return record.levelno >= logging.WARNING or record.name == PROGRESS.name

    def emit(self, record) -> None:
        stream = sys.stderr                    # looked up per record (tests capture it)
        msg = self.format(record)
        kind = getattr(record, STATUS_LINE, None)
        if kind is not None and stream.isatty():
            stream.write("\r" + msg + ("\n" if kind == "final" else ""))
            self.line_open = kind != "final"
        else:
            stream.write(("\n" if self.line_open else "") + msg + "\n")
            self.line_open = False
        stream.flush()


@contextlib.contextmanager
def console():
    """Show the library's log (Console) for the duration of one command."""
    handler = Console()
    loggers = [logging.getLogger(name) for name in LOGGED_PACKAGES]
    level = PROGRESS.level
    PROGRESS.setLevel(logging.INFO)
    for lg in loggers:
        lg.addHandler(handler)
    try:
        yield handler
    finally:
        for lg in loggers:
            lg.removeHandler(handler)
        PROGRESS.setLevel(level)


def _source(args) -> str:
    """Where a case error is: the case file, or the case a resumed run was started with."""
    if getattr(args, "case", None):
        return f" in {args.case}"
    if getattr(args, "resume", None):
        return f" in the case of the run saved in {args.resume}"
    return ""


def _stopped(args) -> int:
    print(f"\ninterrupted: hybrid {args.command} stopped before it finished", file=sys.stderr)
    return EXIT_INTERRUPTED


def _crashed(args, exc: Exception) -> int:
    """A bug (an exception no error path expected): one line on stderr, the traceback in a
    file for the report, exit 3."""
    path = crash_report(time.strftime('%Y%m%d-%H%M%S'), os.getpid())
    try:
        path.write_text(f"hybrid {' '.join(sys.argv[1:])}\n\n{traceback.format_exc()}")
        where = f"the traceback is in {path}"
    except OSError:
        where = "the traceback could not be saved"
    print(f"error: hybrid {args.command} crashed with {type(exc).__name__}: {exc}. This is a bug "
          f"in hybrid, not in your input: {where}; please report it with that file.",
          file=sys.stderr)
    return EXIT_RUN_FAILED


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except KeyboardInterrupt:              # Ctrl-C before a command began: nothing to keep
        print("\ninterrupted while reading the command line; nothing was done", file=sys.stderr)
        return EXIT_INTERRUPTED
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        with console():
            return args.func(args)
    except (DataFileError, casefile.OptionError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except casefile.CaseError as exc:
        print(f"error{_source(args)}: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except TimeStepError as exc:
        print(f"error{_source(args)}: [run] dt: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        return _stopped(args)
    except OSError as exc:            # a disk full or a folder that may not be written
        what = (exc.strerror if isinstance(exc, ResultsWriteError) else
                f"could not write or read {exc.filename or 'a file'} ({exc.strerror or exc})")
        print(f"error: {what}: free space on its disk, or give a path you may write",
              file=sys.stderr)
        return EXIT_WRITE_FAILED
    except Exception as exc:          # noqa: BLE001 - a bug: said in one line, never a traceback
        if _interrupted(exc):
            return _stopped(args)
        cause = _input_error(exc)
        if cause is not None:         # an input error another error carried: exit 2, as it is
            print(f"error{_source(args)}: {cause}", file=sys.stderr)
            return EXIT_USER_ERROR
        return _crashed(args, exc)
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
