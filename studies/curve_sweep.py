"""Response curves over angles: cached per angle, claimed per angle, computed on any executor.

Cache: one file per angle in ``cache_dir``, named by a content hash of design (with its
angle) + material + mesh settings + solver settings + top pressure + the curve function. A
curve is written atomically as soon as it arrives, so an interrupted sweep (even ``kill -9``)
keeps every finished angle and a rerun computes only the missing ones. An angle whose
computation raises is listed with its reason in the result's ``failures`` — never silently
dropped. A curve that cannot be written to the cache (a full disk) is kept in memory for this
run's outputs and listed in ``cache_failures``: losing a finished solve because the cache, an
optimisation, failed would be worse than recomputing it in the next run.

Concurrent sweeps on one cache solve each curve once: a sweep claims an angle
(:mod:`studies.claims`, a lock file beside the cache entry) before computing it; an angle
claimed by another run is waited for and then read from the cache (or computed here if that
run failed or died). A serial sweep claims one angle at a time, so that two serial runs share
the angles; a pool claims every free angle at its start.

Executors: ``None`` runs the angles one after another in this process; any
:class:`concurrent.futures.Executor` works, e.g. a ``ProcessPoolExecutor`` (``--workers N``)
or a Dask cluster's ``Client(address).get_executor()`` (``--dask tcp://host:port``). Curves
travel back to this process (workers need no shared file system), and this process alone
writes the cache.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import hashlib
import json
import logging
import os
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fea.curve import CURVE_FORMAT_VERSION
from studies.atomic import atomic_path, check_writable, remove_stale_temps
from studies.claims import claim
from studies.schema import content_id

__all__ = [
    "CACHE_VERSION",
    "DEFAULT_CACHE_DIR",
    "CurveSweep",
    "callable_name",
    "curve_cache_key",
    "fea_defaults",
    "failure_reason",
    "seed_cache",
    "settings_hash",
    "sweep_curves",
]

logger = logging.getLogger(__name__)

#: Part of every cache key, with the solver's own `fea.curve.CURVE_FORMAT_VERSION`.
CACHE_VERSION = "1"
DEFAULT_CACHE_DIR = Path(".cache") / "fea-curves"


def settings_hash(obj: Any) -> str:
    """Content hash of a settings object: its ``content_hash()`` if it has one, else a
    SHA-256 of its dataclass fields (or its ``repr``)."""
    method = getattr(obj, "content_hash", None)
    if callable(method):
        return str(method())
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        text = type(obj).__qualname__ + json.dumps(dataclasses.asdict(obj), sort_keys=True,
                                                   default=repr)
    else:
        text = repr(obj)
    return hashlib.sha256(text.encode()).hexdigest()


def callable_name(fn: Callable) -> str:
    """``module.qualname`` of a function (part of the cache key)."""
    return f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', repr(fn))}"


def curve_cache_key(design, material, mesh, solver, p_max_mpa: float, fn: Callable) -> str:
    """The cache key of one angle's curve (hex)."""
    parts = [settings_hash(x) for x in (design, material, mesh, solver)]
    return content_id(*parts, repr(float(p_max_mpa)), callable_name(fn), CACHE_VERSION,
                      CURVE_FORMAT_VERSION)


def _compute_one(fn: Callable, design, material, p_max_mpa: float, mesh, solver):
    """Worker task: one angle's curve and its wall time (runs in a worker process)."""
    start = time.perf_counter()
    curve = fn(design, material=material, p_max_mpa=p_max_mpa, mesh=mesh, solver=solver)
    return curve, time.perf_counter() - start


def _run(executor: cf.Executor | None, tasks: list[tuple[float, tuple]]
         ) -> Iterator[tuple[float, Any, BaseException | None]]:
    """Yield ``(theta, result, error)`` as the tasks finish."""
    if executor is None:
        for theta, args in tasks:
            try:
                yield theta, _compute_one(*args), None
            except Exception as exc:  # noqa: BLE001 - every failure is reported with its reason
                yield theta, None, exc
        return
    futures = {executor.submit(_compute_one, *args): theta for theta, args in tasks}
    try:
        for fut in cf.as_completed(futures):
            try:
                yield futures[fut], fut.result(), None
            except Exception as exc:  # noqa: BLE001
                yield futures[fut], None, exc
    finally:
        for fut in futures:
            fut.cancel()


def failure_reason(exc: BaseException) -> str:
    """``Type: first line of the message`` of an exception."""
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}".rstrip(": ")


def fea_defaults(design, material, mesh, solver, compute_curve, load_curve):
    """The arguments with None replaced by the defaults: ``SPADesign()``, ``fea.TPU_95A``,
    ``MeshSettings()``, ``fea.SolverSettings()``, ``fea.response_curve``,
    ``fea.ResponseCurve.load``."""
    if design is None:
        from geometry import SPADesign
        design = SPADesign()
    if mesh is None:
        from geometry import MeshSettings
        mesh = MeshSettings()
    if material is None or solver is None or compute_curve is None or load_curve is None:
        import fea
        material = fea.TPU_95A if material is None else material
        solver = fea.SolverSettings() if solver is None else solver
        compute_curve = fea.response_curve if compute_curve is None else compute_curve
        load_curve = fea.ResponseCurve.load if load_curve is None else load_curve
    return design, material, mesh, solver, compute_curve, load_curve


def _lock_path(entry: Path) -> Path:
    return entry.with_name(entry.name + ".lock")


def _cache_entries(thetas, design, material, mesh, solver, p_max_mpa, compute_curve,
                   cache: Path) -> tuple[dict, dict, dict]:
    """Design, cache key and cache file of every angle."""
    designs = {t: dataclasses.replace(design, theta_deg=t) for t in thetas}
    keys = {t: curve_cache_key(designs[t], material, mesh, solver, p_max_mpa, compute_curve)
            for t in thetas}
    paths = {t: cache / f"curve-{t:g}deg-{keys[t]}.parquet" for t in thetas}
    return designs, keys, paths


def seed_cache(curves: Mapping[float, Any], *, design=None, material=None, mesh=None,
               solver=None, p_max_mpa: float = 0.6,
               cache_dir: str | os.PathLike = DEFAULT_CACHE_DIR) -> list[float]:
    """Put curves computed elsewhere (e.g. the shipped table) into the sweep cache.

    A curve is taken for its angle only if its ``meta["key"]`` is the content hash
    (`fea.curve.curve_key`) of exactly these design, material, mesh and solver settings at
    that angle, with the default levels (`fea.curve.CURVE_STEP_MPA`) up to ``p_max_mpa``,
    i.e. only if `fea.response_curve` would have produced it. Angles already cached are left alone.

    Returns
    -------
    list of float
        The angles written to the cache.
    """
    from fea.curve import CURVE_STEP_MPA, curve_key, curve_pressures_mpa, response_curve

    design, material, mesh, solver, compute_curve, _ = fea_defaults(
        design, material, mesh, solver, response_curve, None)
    cache = Path(cache_dir)
    thetas = sorted(float(t) for t in curves)
    designs, _, paths = _cache_entries(thetas, design, material, mesh, solver, p_max_mpa,
                                       compute_curve, cache)
    levels = curve_pressures_mpa(p_max_mpa, CURVE_STEP_MPA)
    seeded = []
    for t in thetas:
        meta = getattr(curves[t], "meta", None) or {}
        if paths[t].is_file() or meta.get("key") != curve_key(designs[t], material, mesh,
                                                               solver, levels):
            continue
        cache.mkdir(parents=True, exist_ok=True)
        with atomic_path(paths[t]) as tmp:
            curves[t].save(tmp)
        seeded.append(t)
    return seeded


@dataclass
class CurveSweep:
    """Curves of a sweep over angles.

    Attributes
    ----------
    curves
        Curve per finished angle (degrees).
    designs
        The design at every requested angle.
    info
        Per finished angle: ``computed`` (bool), ``wall_time_s`` if computed, ``cache_file``,
        ``key``.
    failures
        ``{"theta_deg": ..., "reason": ...}`` per angle that failed, by angle.
    computed, cached
        Angles computed in this run and angles taken from the cache.
    cache_failures
        ``{"theta_deg": ..., "reason": ...}`` per computed curve that could not be written to
        the cache (it is in ``curves`` all the same).
    """

    curves: dict[float, Any]
    designs: dict[float, Any]
    info: dict[float, dict[str, Any]]
    failures: list[dict[str, Any]]
    computed: list[float]
    cached: list[float]
    cache_failures: list[dict[str, Any]] = field(default_factory=list)

    def load_cached(self, theta: float, path: Path, load_curve: Callable[[Path], Any]) -> bool:
        """Take ``theta``'s curve from the cache file ``path`` if it is there and readable."""
        if not path.is_file():
            return False
        try:
            self.curves[theta] = load_curve(path)
        except Exception as exc:  # noqa: BLE001 - an unreadable entry is recomputed
            logger.warning("cache entry %s unreadable (%s); recomputing", path, exc)
            return False
        self.cached.append(theta)
        self.info[theta] = {"computed": False}
        return True

    def store(self, theta: float, curve: Any, wall_s: float, path: Path) -> None:
        """Keep a computed curve and write it to the cache file ``path``; a failed cache write
        is logged and listed in ``cache_failures``, the curve is kept all the same."""
        self.curves[theta] = curve
        self.computed.append(theta)
        self.info[theta] = {"computed": True, "wall_time_s": wall_s}
        try:
            with atomic_path(path) as tmp:
                curve.save(tmp)
        except OSError as exc:
            self.cache_failures.append({"theta_deg": theta, "reason": failure_reason(exc)})
            logger.warning("theta %g deg: the curve could not be written to the cache (%s); it "
                           "is kept for this run's outputs, a rerun will compute it again",
                           theta, self.cache_failures[-1]["reason"])


def sweep_curves(
    thetas: Iterable[float],
    *,
    design=None,
    material=None,
    mesh=None,
    solver=None,
    p_max_mpa: float = 0.6,
    compute_curve: Callable | None = None,
    load_curve: Callable[[Path], Any] | None = None,
    cache_dir: str | os.PathLike = DEFAULT_CACHE_DIR,
    executor: cf.Executor | None = None,
    progress: bool = True,
) -> CurveSweep:
    """Response curves over angles, from the cache or computed (see
    :func:`studies.sweep.fea_dataset` for the parameters)."""
    design, material, mesh, solver, compute_curve, load_curve = fea_defaults(
        design, material, mesh, solver, compute_curve, load_curve)
    thetas = sorted({float(t) for t in thetas})
    if not thetas:
        raise ValueError("thetas must name at least one angle, got none")
    cache = check_writable(cache_dir, flag="cache_dir", folder=True)
    cache.mkdir(parents=True, exist_ok=True)
    for stale in remove_stale_temps(cache):
        logger.info("removed a temporary file left by an interrupted run: %s", stale)
    designs, keys, paths = _cache_entries(thetas, design, material, mesh, solver, p_max_mpa,
                                          compute_curve, cache)
    done = CurveSweep(curves={}, designs=designs, info={}, failures=[], computed=[], cached=[])
    for t in thetas:
        done.load_cached(t, paths[t], load_curve)
    # longest first, so that a pool does not end on one slow angle while the other workers
    # idle: the more slanted the chambers, the longer their walls and the larger the mesh
    # (θ = 35°: 66,899 DOFs and 1.7x the time of θ = 90° on the default mesh)
    pending = [t for t in sorted(thetas, key=lambda t: -abs(t - 90.0)) if t not in done.curves]
    logger.info("%d angle(s): %d cached, %d to compute", len(thetas), len(done.cached),
                len(pending))

    from tqdm.auto import tqdm

    with tqdm(total=len(thetas), initial=len(done.cached), desc="FEA angles", unit="angle",
              disable=not progress) as bar:
        waited = False
        # serially, claim one angle at a time, so that concurrent runs share the angles; a
        # pool gets every free angle at once
        limit = 1 if executor is None else len(pending)
        while pending:
            # claim what no other run is computing; when nothing was free last round, wait
            # for the first angle another run holds
            claims, busy, later = {}, [], []
            for t in pending:
                if len(claims) >= limit:
                    later.append(t)
                    continue
                held = claim(_lock_path(paths[t]), wait=waited and not claims and not busy)
                if held is None:
                    busy.append(t)
                elif done.load_cached(t, paths[t], load_curve):  # finished by the other run
                    held.release()
                    bar.update(1)
                else:
                    claims[t] = held
            if busy and not claims:
                logger.info("%d angle(s) being computed by another run on %s; waiting",
                            len(busy), cache)
            waited = not claims
            tasks = [(t, (compute_curve, designs[t], material, p_max_mpa, mesh, solver))
                     for t in claims]
            try:
                for t, result, error in _run(executor, tasks):
                    if error is not None:
                        done.failures.append({"theta_deg": t, "reason": failure_reason(error)})
                        logger.error("theta %g deg failed: %s", t, done.failures[-1]["reason"])
                    else:
                        done.store(t, *result, paths[t])
                    claims.pop(t).release()
                    bar.set_postfix_str(f"last {t:g} deg")
                    bar.update(1)
            finally:
                for held in claims.values():
                    held.release()
            pending = [t for t in pending if t in busy or t in later]
    for t in done.curves:
        cached = t not in {f["theta_deg"] for f in done.cache_failures}
        done.info[t].update(cache_file=paths[t].name if cached else None, key=keys[t])
    done.failures.sort(key=lambda f: f["theta_deg"])
    done.computed.sort()
    return done
