"""Where gpusim finds a technique, and what it checks in one: the registry (the ``Technique``
protocol and the defaults of its optional members are ``gpusim.technique.protocol``).

A technique is a Python module (built in, in any file, or in an installed package) that provides

- ``NAME: str``: the name its results carry (file names, JSON, sweep rows): letters, digits,
  ``_``, ``.`` or ``-``;
- ``Params``: a frozen dataclass, one field per parameter, each with a default and, in its
  ``metadata``, ``doc`` and any of ``min``/``max``/``choices``/``only_with`` (``gpusim.technique.params``),
  so that ``--set key=value`` and sweep axes are parsed and checked before anything runs;
- ``run(p, machine, level, listener=None) -> gpusim.records.frame.FrameResult``: the frame costed on
  ``machine`` at fidelity ``level``, usually a ``gpusim.graph.frame_graph.FrameGraph`` declared from ``p``
  and handed to ``gpusim.graph.execute.run_graph``; ``listener`` is told every draw as it is costed;

and optionally

- ``ROWS: list[gpusim.records.rows.Row]``: published rows it reproduces (default: none);
- ``metric(frame, name) -> float``: the value of a row's metric (default: ``frame.total_ms``
  for every name);
- ``metric_steps(frame, name) -> list[DrawCost]``: the steps whose largest names a row's
  bottleneck (default: the steps of the metric's kind);
- ``REPORT_SECTION``: its section of the reproduction report, a callable
  ``section(out, data) -> list[str]`` or the name of one (``"pkg.mod"`` for its ``section``,
  or ``"pkg.mod:function"``), a function of the report's records alone;
- ``REPORT_DATA``: what that section shows beyond its rows' frames, a callable
  ``collect(data) -> dict`` or the name of one, called where the report's records are built
  (``gpusim.validation.report_data``): it costs the runs no row makes (``data.take_runs``) and
  returns the other figures the section reads (``data.study(tech)``);
- ``forget_evaluations()``: drop the evaluations it keeps for parameter sets a caller is done
  with (default: every ``lru_cache`` at the module's top level is cleared);
- ``peak_bytes(p) -> gpusim.technique.budget.MemoryEstimate``: the peak memory of a run at ``p``, from its
  sizes, so that ``gpusim run`` and ``gpusim sweep`` refuse what the machine cannot hold before
  starting (default: none, not checked);
- ``PREDICTIONS: list[Row]``: rows of its own design that no source publishes, predicted blind
  (``gpusim.validation.predictions``; default: none);
- ``EXTREMES: dict[str, dict]``: its own extreme points for ``gpusim extremes``, a label to
  parameter overrides (default: none);
- ``extremes_steps(p) -> list[(label, overrides, relative size)]``: its own one-storage-step
  moves of ``p`` for ``gpusim extremes`` (default: none).

The registry knows techniques by name through the entry-point group ``gpusim.techniques``
(``name = "package.module"``): gpusim's own three are registered there by its pyproject.toml
exactly as an installed package registers its own, so the engine names no technique and imports
nothing from ``passes``. Anything that looks like a path (ends in ``.py`` or has a ``/``) is a
technique file, imported from there. Every technique, from wherever, is checked against the
protocol when it is loaded; what is missing or wrong is one ``GpusimError`` line. The module is
left as it was: callers read an optional member through its accessor in
``gpusim.technique.protocol`` (``protocol.rows(tech)``, ``protocol.metric(tech, frame, name)``),
which gives its default.
"""
from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import dataclasses
import functools
import hashlib
import importlib
import importlib.metadata
import importlib.util
import inspect
import math
import os
import re
import sys
import traceback
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Callable

from gpusim.errors import GpusimError
from gpusim.io.inputfile import check_regular
from gpusim.records.rows import Row
from gpusim.technique import protocol
from gpusim.technique.params import definition_problems
from gpusim.technique.protocol import REQUIRED, Technique, default_metric

__all__ = ["GROUP", "REQUIRED", "Technique", "TechniqueFault", "all_techniques", "check",
           "check_frame", "default_metric", "forget", "forget_everything", "get", "load_file",
           "names", "refresh", "report_section", "report_sections", "resolve", "run_frame"]

if TYPE_CHECKING:
    from gpusim.machines import Machine
    from gpusim.records.frame import FrameResult

GROUP = "gpusim.techniques"
FILE_PACKAGE = "gpusim_file_techniques"
"""Technique files are imported as ``gpusim_file_techniques.<file stem>`` (never under a bare
name, which could shadow an installed module), so parameter errors name the file's stem."""
NAME_RE = re.compile(r"[A-Za-z0-9_.-]+")
HINT = "a technique module defines NAME, Params and run; see the README's Writing a technique"


# --- checking ------------------------------------------------------------------------------------

def _run_problem(run) -> str | None:
    if not callable(run):
        return "run is not a function"
    try:
        inspect.signature(run).bind(None, None, None)
    except TypeError:
        return "run must take (p, machine, level, listener=None)"
    except ValueError:  # a builtin without a signature: trust it
        pass
    return None


def _params_problem(cls) -> str | None:
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
        return "Params is not a dataclass"
    if not cls.__dataclass_params__.frozen:
        return "Params is not frozen (@dataclass(frozen=True))"
    bare = [f.name for f in dataclasses.fields(cls)
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    if bare:
        return f"Params field(s) {', '.join(bare)} have no default"
    return "; ".join(definition_problems(cls)) or None


def check(module: ModuleType, where: str) -> ModuleType:
    """``module`` checked against the protocol and returned unchanged (its optional members keep
    their absence: ``gpusim.technique.protocol`` gives their defaults); otherwise one
    ``GpusimError`` line, prefixed with ``where``, saying what is missing or wrong."""
    missing = [n for n in REQUIRED if not hasattr(module, n)]
    if missing:
        raise GpusimError(f"{where}: not a technique: missing {', '.join(missing)} ({HINT})")
    problems = []
    name = module.NAME
    if not isinstance(name, str) or not NAME_RE.fullmatch(name):
        problems.append(f"NAME must be a non-empty string of letters, digits, _ . or -, "
                        f"got {str(name)[:40]!r}")
    problems += [p for p in (_params_problem(module.Params), _run_problem(module.run)) if p]
    rows = getattr(module, "ROWS", [])
    if not isinstance(rows, (list, tuple)) or not all(isinstance(r, Row) for r in rows):
        problems.append("ROWS must be a list of gpusim.records.rows.Row")
    for opt in protocol.FUNCTIONS:
        if hasattr(module, opt) and not callable(getattr(module, opt)):
            problems.append(f"{opt} is not a function")
    for member in ("REPORT_SECTION", "REPORT_DATA"):
        sec = getattr(module, member, None)
        if sec is not None and not (callable(sec) or isinstance(sec, str)):
            problems.append(f"{member} must be a function or a module name")
    if problems:
        raise GpusimError(f"{where}: not a technique: {'; '.join(problems)}")
    return module


def _load_error(where: str, exc: BaseException) -> GpusimError:
    if isinstance(exc, GpusimError):
        return GpusimError(f"{where}: {str(exc).splitlines()[0] if str(exc) else 'bad input'}")
    text = " ".join(str(exc).split()) or "no message"
    if isinstance(exc, SyntaxError) and exc.lineno:
        text = f"{exc.msg} (line {exc.lineno})"
    return GpusimError(f"{where}: cannot load: {type(exc).__name__}: {text[:300]}")


# --- technique files -----------------------------------------------------------------------------

_FILES: dict[Path, ModuleType] = {}


def is_file_ref(ref: str) -> bool:
    """Whether a technique reference is a file (ends in ``.py`` or holds a path separator)
    rather than a registered name."""
    ref = str(ref)
    return ref.endswith(".py") or "/" in ref or os.sep in ref


def _module_name(path: Path) -> str:
    stem = re.sub(r"\W", "_", path.stem) or "technique"
    name = f"{FILE_PACKAGE}.{stem}"
    taken = sys.modules.get(name)
    if taken is not None and Path(getattr(taken, "__file__", "")) != path:
        name += "_" + hashlib.sha256(str(path).encode()).hexdigest()[:8]
    return name


def load_file(path: str | Path) -> ModuleType:
    """The technique in the Python file ``path``, imported once per process and checked.
    A missing file, one that is not a regular file of a sane size (``gpusim.io.inputfile``, checked
    before it is imported), an import that fails and a module that is not a technique are one
    line naming the file."""
    shown = str(path)
    p = Path(path).expanduser()
    if p.is_dir() or not os.path.lexists(p):
        raise GpusimError(f"no technique file {shown} ({'a folder' if p.is_dir() else 'not found'})")
    check_regular(p, "technique")  # a device, a named pipe, a symlink loop, a huge file
    p = p.resolve()
    if p in _FILES:
        return _FILES[p]
    name = _module_name(p)
    spec = importlib.util.spec_from_file_location(name, p)
    if spec is None or spec.loader is None:
        raise GpusimError(f"{shown}: cannot load: not a Python source file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # a dataclass looks its module up while the file executes
    try:
        try:
            spec.loader.exec_module(module)
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # a technique file's own failure, SystemExit included
            raise _load_error(shown, exc) from None
        check(module, shown)
    except BaseException:
        sys.modules.pop(name, None)
        raise
    module.__technique_file__ = str(p)
    _FILES[p] = module
    return module


class TechniqueFault(GpusimError):
    """A technique's own bug, met where it is run: a technique file's ``run`` raised, or a
    ``run`` returned no whole frame (not a ``FrameResult``, or a cost that is not finite). One
    line on the command line, like bad input; ``kind`` is the outcome ``gpusim extremes``
    records (``crash``, ``nan`` or ``inf``), ``frame`` the frame returned, if there was one."""

    def __init__(self, message: str, kind: str = "crash", frame: FrameResult | None = None):
        super().__init__(message)
        self.kind, self.frame = kind, frame


def _shown_name(tech: ModuleType) -> str:
    """A technique as its refusals name it: its file, else its name."""
    return getattr(tech, "__technique_file__", None) or f"technique {tech.NAME}"


def file_failure(tech: ModuleType, exc: BaseException, member: str = "run") -> TechniqueFault | None:
    """A file technique's own exception (its ``member``, ``run`` or ``peak_bytes``, raised
    ``exc``) as one line naming the file's innermost line on the way, so that a user's bug reads
    like bad input; None for a technique that is not from a file, or for a ``GpusimError``
    (already one line)."""
    path = getattr(tech, "__technique_file__", None)
    if path is None or isinstance(exc, GpusimError):
        return None
    lines = [f.lineno for f in traceback.extract_tb(exc.__traceback__) if f.filename == path]
    at = f" (line {lines[-1]})" if lines else ""
    text = " ".join(str(exc).split()) or "no message"
    return TechniqueFault(f"{path}: {member} failed{at}: {type(exc).__name__}: {text[:300]}")


def check_frame(tech: ModuleType, frame) -> FrameResult:
    """``frame``, what ``tech.run`` returned, if it is a whole frame: a ``FrameResult`` whose
    costs (and every other number its JSON view holds) are finite; else a ``TechniqueFault``
    naming the technique and, for a cost, the innermost step holding it."""
    from gpusim.records.frame import FrameResult  # heavy (the draw records and numba): deferred

    where = _shown_name(tech)
    if not isinstance(frame, FrameResult):
        raise TechniqueFault(f"{where}: run returned {frame!r:.40}, not a gpusim.records.frame.FrameResult")
    try:
        bad = frame.non_finite()
    except Exception as exc:  # a FrameResult holding what no frame holds
        text = " ".join(str(exc).split())
        raise TechniqueFault(f"{where}: run returned a malformed frame: "
                             f"{type(exc).__name__}: {text[:200]}") from None
    if bad:
        (path, value), more = bad[0], len(bad) - 1
        kind = "nan" if any(math.isnan(v) for _, v in bad) else "inf"
        raise TechniqueFault(f"{where}: run returned a frame whose costs are not finite: "
                             f"{path} = {value}" + (f" (and {more} other values)" if more else ""),
                             kind, frame)
    return frame


def run_frame(tech: ModuleType, p, machine: Machine, level: str, listener=None) -> FrameResult:
    """The frame of ``tech`` at parameters ``p`` on ``machine`` at ``level``, ``listener`` told
    every draw where its ``run`` takes one: the one place ``gpusim run``, ``sweep`` and
    ``extremes`` run a technique, so each meets a technique's bug (a file's exception, a return
    that is not a whole frame) as the same ``TechniqueFault`` line. Its draws are evaluated as
    the level needs them (``gpusim.cost.costing.evaluation_for``: traced only at a level that
    reads no pixel)."""
    from gpusim.cost.costing import evaluation_for  # numpy: deferred, so loading a technique's
    from gpusim.cost.listen import run_keywords  # name starts fast

    try:
        with evaluation_for(level):
            frame = tech.run(p, machine, level, **run_keywords(tech.run, listener))
    except Exception as exc:
        failure = file_failure(tech, exc)
        if failure is None:
            raise
        raise failure from None
    return check_frame(tech, frame)


# --- registered techniques -----------------------------------------------------------------------

_REGISTRY: dict[str, object] | None = None   # name -> EntryPoint
_CONFLICTS: dict[str, list[str]] = {}
_LOADED: dict[str, ModuleType] = {}


def refresh() -> None:
    """Forget the entry points read and the techniques loaded by name (after installing a
    package, or in a test that changes the entry points)."""
    global _REGISTRY
    _REGISTRY = None
    _CONFLICTS.clear()
    _LOADED.clear()


def _registry() -> dict[str, object]:
    global _REGISTRY
    if _REGISTRY is None:
        reg: dict[str, object] = {}
        for ep in importlib.metadata.entry_points(group=GROUP):
            if ep.name in reg and reg[ep.name].value != ep.value:
                _CONFLICTS.setdefault(ep.name, [reg[ep.name].value]).append(ep.value)
                continue
            reg.setdefault(ep.name, ep)
        _REGISTRY = reg
    return _REGISTRY


def forget(tech: ModuleType) -> None:
    """Drop what a technique module keeps between runs, so that a caller done with a set of its
    parameters (``gpusim reproduce`` after a group of rows) does not hold it to the end: what its
    ``forget_evaluations()`` drops (the per-parameter evaluations, keeping the scene's G-buffer
    and the like that other parameters reuse), or else every ``functools.lru_cache`` at its top
    level. The memory is then handed back to the system (``release_freed_memory``)."""
    protocol.forget_evaluations(tech)
    release_freed_memory()


def forget_everything(tech: ModuleType) -> None:
    """``forget``, and every cache at the top level of every loaded module of the technique's
    package besides (``cache_clear``: its scenes' G-buffers and colour frames, which
    ``forget_evaluations`` keeps for other parameter sets): what a caller done with a technique
    (``gpusim.validation.reproduce.predict_rows`` after its last group of rows) or timing a run
    from scratch clears, so no later run holds or reuses it."""
    protocol.forget_evaluations(tech)
    package = tech.__name__.rpartition(".")[0] or tech.__name__
    for mod_name, mod in list(sys.modules.items()):
        if mod is None or not (mod_name == package or mod_name.startswith(package + ".")):
            continue
        for value in list(vars(mod).values()):
            clear = getattr(value, "cache_clear", None)
            if callable(clear) and hasattr(value, "cache_info"):
                clear()
    release_freed_memory()


def release_freed_memory() -> None:
    """Ask the C allocator to return the memory freed so far to the system (glibc's
    ``malloc_trim``; nothing elsewhere). glibc keeps freed blocks of up to 32 MB in the process
    for reuse, and what is freed in the middle of its heap is not returned by itself: after
    evaluations are dropped, the process would go on holding their pages, and the next run's
    arrays, of other sizes, would be taken from the system besides them."""
    trim = _malloc_trim()
    if trim is not None:
        trim(0)


@functools.lru_cache(maxsize=1)
def _malloc_trim():
    if not sys.platform.startswith("linux"):
        return None
    try:
        return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim
    except (OSError, AttributeError):  # not glibc
        return None


def names() -> list[str]:
    """The registered technique names, in entry-point order."""
    return list(_registry())


def module_names() -> list[str]:
    """The modules the registered techniques live in (without importing them): what a worker
    process may import ahead of its first point."""
    return [ep.value.split(":")[0] for ep in _registry().values()]


def _unknown(name: str) -> GpusimError:
    known = names()
    if not known:
        return GpusimError(f"unknown technique {name!r} (known: none: no package registers the "
                           f"{GROUP} entry points; install gpusim with python -m pip install -e .)")
    return GpusimError(f"unknown technique {name!r} (known: {', '.join(known)}; or a technique "
                       f"file, path/to/technique.py)")


def _load_registered(name: str) -> ModuleType:
    if name in _LOADED:
        return _LOADED[name]
    reg = _registry()
    if name not in reg:
        raise _unknown(name)
    if name in _CONFLICTS:
        raise GpusimError(f"technique {name!r} is registered by more than one package "
                          f"({', '.join(_CONFLICTS[name])}): uninstall one")
    ep = reg[name]
    where = f"technique {name!r} (entry point {ep.value})"
    try:
        module = ep.load()
    except KeyboardInterrupt:
        raise
    except BaseException as exc:
        raise _load_error(where, exc) from None
    if not isinstance(module, ModuleType):
        raise GpusimError(f"{where}: not a technique: the entry point must name a module")
    check(module, where)
    if module.NAME != name:
        raise GpusimError(f"{where}: its NAME is {module.NAME!r}; an entry point's name must be "
                          f"its technique's NAME")
    _LOADED[name] = module
    return module


def resolve(ref: str, base: str | Path | None = None) -> str:
    """A technique reference made independent of the current folder: a name is kept, a file
    becomes its absolute path (a relative one taken from ``base``, else the current folder)."""
    if not is_file_ref(ref):
        return ref
    p = Path(ref).expanduser()
    if not p.is_absolute() and base is not None:
        p = Path(base) / p
    return str(p.absolute())


def get(ref: str, base: str | Path | None = None) -> ModuleType:
    """The technique ``ref`` names: a registered name, or a technique file (relative to
    ``base`` when given)."""
    if not isinstance(ref, str) or not ref:
        raise GpusimError(f"a technique is a name or a file, got {ref!r}")
    if is_file_ref(ref):
        return load_file(resolve(ref, base) if base is not None else ref)
    return _load_registered(ref)


def all_techniques() -> dict[str, ModuleType]:
    """Every registered technique by name, loaded and checked (file techniques are not
    registered: they are used where they are named)."""
    return {name: _load_registered(name) for name in names()}


# --- report sections -----------------------------------------------------------------------------

def _named_callable(spec: str, where: str) -> Callable:
    mod, _, attr = spec.partition(":")
    try:
        obj = importlib.import_module(mod)
        for part in (attr or "section").split("."):
            obj = getattr(obj, part)
    except KeyboardInterrupt:
        raise
    except BaseException as exc:
        raise _load_error(where, exc) from None
    return obj


def report_section(tech: ModuleType) -> Callable | None:
    """A technique's report section (``REPORT_SECTION``), or None when it has none."""
    where = f"report section of {tech.NAME}"
    sec = protocol.report_section(tech)
    if callable(sec):
        return sec
    if isinstance(sec, str):
        return _named_callable(sec, where)
    return None


def report_collector(tech: ModuleType) -> Callable | None:
    """What a technique's section shows beyond its rows' frames (``REPORT_DATA``), or None."""
    sec = getattr(tech, "REPORT_DATA", None)
    if callable(sec):
        return sec
    if isinstance(sec, str):
        return _named_callable(sec, f"report data of {tech.NAME}")
    return None


def report_sections(out, *args, around: Callable | None = None) -> list[str]:
    """The report's technique sections in registry order: each registered technique's section
    called as ``section(out, *args)`` (it writes its pictures into ``out``), its Markdown lines
    joined. ``around(tech)``, if given, is a context manager entered for each registered
    technique, with a section or not, around its turn (the report holds a technique's records
    there). After each turn what any technique keeps is dropped (``forget``: a section may run
    other techniques than its own), so that the sections do not add up."""
    md: list[str] = []
    techs = all_techniques()
    for tech in techs.values():
        section = report_section(tech)
        with around(tech) if around is not None else contextlib.nullcontext():
            if section is not None:
                md += section(out, *args)
        for t in techs.values():
            forget(t)
    return md
