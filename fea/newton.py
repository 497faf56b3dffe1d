"""Newton with backtracking line search, and load stepping with extrapolation and cut-back.

The load path runs piecewise linearly through the requested levels (pressure and prescribed
displacements together), starting from rest. Each segment is crossed in increments whose size
is controlled in pressure units: ``first_step_pa`` from rest, growing by ``growth`` up to
``max_step_pa`` after easy increments, halved on failure (no convergence in ``max_newton``
iterations, or inverted elements) down to ``min_step_pa``; below that the march stops and
reports why. Each increment starts from the extrapolation of the previous converged states
(linear from two, then quadratic from three; linear was measured 2.5-3x fewer iterations than
restarting from the last state); the first from rest, from the tangent predictor (below).
An increment whose predecessor had to re-assemble the tangent starts with a fresh one at its
predictor: the old tangent's first step was then mostly rejected (theta = 35, default mesh:
37 instead of 67 Newton iterations for 15 instead of 12 tangents, 35.6 s instead of 41.4 s;
theta = 90: 23.3 s instead of 26.2 s).

An increment that changes the prescribed displacements starts from the consistent (tangent)
predictor instead: the free DOFs follow the prescribed increment ``du_c`` through the
linearised equilibrium ``K_ff du_f = -K_fc du_c`` (and the pressure increment with it), with
``K_fc du_c`` taken as the directional derivative of the residual. Moving the constrained
nodes alone, as before, inverted the first element layer of a 4 x 4 x 4 P2 block in pure
displacement form on its first 0.25 % of stretch and stopped it short of stretch 1.5.

Large rotations (the ``large-bending`` preset at theta = 35, 196,770 DOFs, whose tip twists
137 deg by 0.7 MPa; ``benchmarks/bench_fea_march.py``) took 141 Newton iterations and 69
tangents; four changes brought that to 80 iterations (of them 11 polishing steps) and 30
tangents, with the tip travel at every level within 3e-6 of before:

- The first increment from rest starts from the tangent predictor as well (with the tangent
  at rest, unloaded). Newton's own first step used the tangent at rest *under* the new
  pressure, whose load stiffness no stress balances yet: for the slender body that tangent
  is nearly singular (smallest eigenvalue of its displacement block 2e-3 N/m unloaded, 6e-4
  at 0.00625 MPa, negative at 0.025 MPa), the step overshot |R| 2.4x (0.025 MPa) to 77x
  (0.00625 MPa), and the increments of 0.025 and 0.0125 MPa failed (11 tangents, 94 s).
- Broyden's inner products weight the pressure DOFs by ``residual_scale**-2`` (Pa against
  m: raw, the pressures outweighed the displacements ~1e8 times and the corrections acted on
  the pressure field only). The iterates reached |R| ~ 1e-3 and from there fresh tangents
  overshot, 3-4 tangents per increment; six increments 0.2 -> 0.7 MPa replayed from the same
  states: 26 tangents before, 17 after.
- A step the line search shortened is followed by a fresh tangent (before: a step with the
  old tangent, rejected 28 times out of 29 in that trace, each an iteration of the
  ``max_newton`` budget: 0.5 MPa failed twice).
- A converged requested level takes up to ``_POLISH_STEPS`` more quasi-Newton steps (a
  residual and a triangular solve each): the soft twisting mode turns a residual at rtol
  into up to 1.6e-4 of tip travel, and the levels should not depend on where the iteration
  happened to stop.

The default design's curves move by at most 2.7e-5 of travel (theta = 35: 11 tangents
before and after; theta = 90: 10 -> 9).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from fea.linsolvers import make_linear_solver
from fea.problem import InvertedElementsError, TLModel
from fea.result import LevelStatus
from fea.settings import SolverSettings

__all__ = ["Jacobian", "Load", "march", "newton"]

log = logging.getLogger(__name__)

#: A step within this fraction of the rest of a segment finishes it.
_FRAC_SLOP = 1e-6
#: Line-search step lengths tried in order.
_ALPHAS = (1.0, 0.5, 0.25, 0.125, 0.0625)
#: An increment that converged in at most this many iterations lets the next one grow.
_EASY_ITERATIONS = 5
#: Broyden corrections kept before the tangent is re-assembled.
_BROYDEN_MEMORY = 12
#: A quasi-Newton step that leaves more than this fraction of |R| triggers a new tangent.
_REFRESH_RATIO = 0.5
#: Extra quasi-Newton steps (no new tangent) after a requested level has converged.
_POLISH_STEPS = 2
#: Fraction of a load increment whose residual change gives the predictor's right-hand side.
_PROBE = 1e-4
#: The volumetric term of the pure-displacement form (`fea.problem`).
_BULK_PENALTY = "dw_tl_bulk_penalty"


@dataclass(frozen=True)
class Load:
    """One load state: cavity pressure (Pa) and prescribed displacements (m) by group."""

    pressure_pa: float
    prescribed_m: tuple[tuple[str, float], ...] = ()

    def lerp(self, other: Load, t: float) -> Load:
        """The load a fraction ``t`` of the way from ``self`` to ``other``."""
        pre = tuple((name, a + t * (b - a))
                    for (name, a), (_, b) in zip(self.prescribed_m, other.prescribed_m,
                                                 strict=True))
        return Load(self.pressure_pa + t * (other.pressure_pa - self.pressure_pa), pre)


@dataclass
class _NewtonOutcome:
    x: NDArray
    iterations: int
    residual: float
    converged: bool
    cause: str
    polished: int = 0  # of ``iterations``: the polishing step after convergence


class Jacobian:
    """The factorised tangent used by `newton`, kept across iterations and increments.

    Attributes
    ----------
    factorisations : int
        Tangent assemblies + factorisations so far.
    """

    def __init__(self, model: TLModel, settings: SolverSettings) -> None:
        self.model = model
        self.solver = make_linear_solver(settings.linear_solver, settings.reuse_factorisation)
        self.ready = False
        self.factorisations = 0

    def refresh(self, x: NDArray) -> None:
        """Assemble and factorise the tangent at ``x`` (may raise InvertedElementsError)."""
        k = self.model.tangent(x)
        t0 = time.perf_counter()
        self.solver.factorize(k, self.model.row_signs)
        self.model.timings["factorize_s"] = (self.model.timings.get("factorize_s", 0.0)
                                             + time.perf_counter() - t0)
        self.ready = True
        self.factorisations += 1

    def solve(self, r: NDArray) -> NDArray:
        """``K^-1 r`` with the last factorised tangent."""
        t0 = time.perf_counter()
        out = self.solver.solve(r)
        self.model.timings["solve_s"] = (self.model.timings.get("solve_s", 0.0)
                                         + time.perf_counter() - t0)
        return out

    def release(self) -> None:
        """Free the factors."""
        self.solver.release()
        self.ready = False


def _scaled_norm(model: TLModel, r: NDArray) -> float:
    return float(np.linalg.norm(r * model.residual_scale))


def _try(model: TLModel, x: NDArray) -> tuple[NDArray | None, float]:
    try:
        r = model.residual(x)
    except InvertedElementsError:
        return None, np.inf
    return r, _scaled_norm(model, r)


def newton(model: TLModel, x0: NDArray, ref: float, settings: SolverSettings,
           jac: Jacobian, polish: bool = False) -> _NewtonOutcome:
    """Solve ``R(x) = 0`` at the model's current load from ``x0``.

    Quasi-Newton: steps use the factorised tangent held by ``jac`` (possibly from an earlier
    state) with Broyden's "good" rank-one corrections (Kelley's limited-memory recursion, its
    inner products weighted by ``residual_scale**-2``), so most iterations cost one residual
    and one triangular solve. The tangent is re-assembled when a step fails to lower ``|R|``
    or contracts it by less than ``_REFRESH_RATIO``, and after a line search: a step from a
    fresh tangent that does not lower ``|R|`` is shortened by backtracking. Converged when
    ``|R| <= rtol * ref`` (scaled norm, see ``TLModel.residual_scale``). ``polish``: then up
    to ``_POLISH_STEPS`` more steps with the factorised tangent at hand (never re-assembled),
    each kept only if it lowers ``|R|``.
    """
    x = x0
    r, err = _try(model, x)
    if r is None:
        return _NewtonOutcome(x0, 0, np.inf, False, "inverted elements at the initial guess")
    tol = settings.rtol * ref
    # Broyden's inner products in units that make displacements (m) and pressures (Pa)
    # commensurate: the pressure DOFs weighted by (h / mu)^2, the inverse of their residual
    # scale (`TLModel.residual_scale`; all ones in the pure-displacement form)
    weight = model.residual_scale ** -2.0
    steps: list[NDArray] = []
    norms: list[float] = []
    fresh = False
    it = 0
    while err > tol:
        if it == settings.max_newton:
            return _NewtonOutcome(x, it, err / ref, False,
                                  f"no convergence in {it} Newton iterations")
        if not jac.ready or len(steps) >= _BROYDEN_MEMORY:
            try:
                jac.refresh(x)
            except InvertedElementsError:
                return _NewtonOutcome(x, it, err / ref, False, "inverted elements")
            steps, norms, fresh = [], [], True
        z = _broyden_step(jac, r, steps, norms, weight)
        if not np.all(np.isfinite(z)):
            return _NewtonOutcome(x, it, err / ref, False, "singular tangent")
        it += 1
        r_t, e_t = _try(model, x + z)
        if e_t < err:
            x, r = x + z, r_t
            steps.append(z)
            norms.append(float((weight * z) @ z))
            if e_t > _REFRESH_RATIO * err:
                jac.ready = False
            err, fresh = e_t, False
        elif not fresh:
            jac.ready = False  # stale tangent: refresh and retry from x
            continue
        else:
            best = (x + z, r_t, e_t)
            for alpha in _ALPHAS[1:]:
                r_a, e_a = _try(model, x + alpha * z)
                if e_a < best[2]:
                    best = (x + alpha * z, r_a, e_a)
                if e_a < err:
                    break
            if best[1] is None:
                return _NewtonOutcome(x, it, err / ref, False, "inverted elements")
            x, r, err = best
            # a step the line search had to shorten leaves the tangent behind: at the new
            # state its chord step was rejected in nearly every case (theta = 35 trace)
            steps, norms, fresh = [], [], False
            jac.ready = False
        log.debug("  iteration %d: |R|/ref = %.3e", it, err / ref)
    extra = 0
    while polish and it > 0 and extra < _POLISH_STEPS:
        z = _broyden_step(jac, r, steps, norms, weight)
        r_t, e_t = _try(model, x + z)
        extra += 1
        if not e_t < err:
            break
        x, r, err = x + z, r_t, e_t
        steps.append(z)
        norms.append(float((weight * z) @ z))
        log.debug("  polished: |R|/ref = %.3e", err / ref)
    return _NewtonOutcome(x, it + extra, err / ref, True, "", polished=extra)


def _broyden_step(jac: Jacobian, r: NDArray, steps: list[NDArray], norms: list[float],
                  weight: NDArray) -> NDArray:
    """The quasi-Newton step ``-H r``: the factorised tangent's, corrected by the Broyden
    updates of the accepted ``steps`` (``norms``: their weighted squared norms)."""
    z = -jac.solve(r)
    for j in range(len(steps) - 1):
        z += steps[j + 1] * ((weight * steps[j]) @ z) / norms[j]
    if steps:
        z /= 1.0 - ((weight * steps[-1]) @ z) / norms[-1]
    return z


def _extrapolate(history: list[tuple[float, NDArray]], s_new: float) -> NDArray:
    """Lagrange extrapolation to path parameter ``s_new`` through the last (up to three)
    converged states: quadratic once three are known, linear before."""
    pts = history[-3:]
    guess = np.zeros_like(pts[-1][1])
    for i, (si, xi) in enumerate(pts):
        w = 1.0
        for j, (sj, _) in enumerate(pts):
            if j != i:
                w *= (s_new - sj) / (si - sj)
        guess += w * xi
    return guess


def _set(model: TLModel, load: Load) -> None:
    model.set_load(load.pressure_pa, dict(load.prescribed_m))


def _tangent_predictor(model: TLModel, jac: Jacobian, x: NDArray, start: Load, end: Load
                       ) -> tuple[NDArray, float] | None:
    """The consistent predictor of the increment ``start -> end`` from the converged ``x``.

    Solves ``K du = -dR`` with the tangent ``K`` at ``x`` (left factorised in ``jac``) and
    ``dR`` the linear change of the free-DOF residual over the increment (prescribed
    displacements and pressure), a forward difference over ``_PROBE`` of it.

    Returns
    -------
    (guess, ref) or None
        The predicted free-DOF vector at ``end`` and the reference of the increment's
        convergence test: the scaled norm of its out-of-balance force ``dR`` without the bulk
        penalty of the pure-displacement form. That part, ``K / mu`` (~770 on the verification
        block) times the rest, once made a residual of 1e-5 of it leave 0.9 % error in the
        reaction force. ``None`` if ``x`` or the probe is inverted. The model's load is left at
        ``end``.
    """
    try:
        _set(model, start)
        r0, s0 = model.residual(x), _shear_residual(model, x)
        jac.refresh(x)
        _set(model, start.lerp(end, _PROBE))
        d_r = (model.residual(x) - r0) / _PROBE
        d_s = (_shear_residual(model, x) - s0) / _PROBE
    except InvertedElementsError:
        return None
    finally:
        _set(model, end)
    return x - jac.solve(d_r), _scaled_norm(model, d_s)


def _shear_residual(model: TLModel, x: NDArray) -> NDArray:
    """The residual (n_free,) without the pure-displacement form's bulk penalty term."""
    return model.evaluator.eval_residual(x, select_term=lambda t: t.name != _BULK_PENALTY)


def march(model: TLModel, levels: list[Load], settings: SolverSettings,
          callback=None, x0: NDArray | None = None
          ) -> tuple[list[LevelStatus], list[NDArray]]:
    """Follow the load path through ``levels`` from rest.

    Parameters
    ----------
    model : TLModel
    levels : list of Load
        Requested load levels, in order.
    settings : SolverSettings
    callback : callable, optional
        ``callback(index, status)`` after each requested level.
    x0 : ndarray, shape (n_free,), optional
        Equilibrium state at rest to start from (default the undeformed state; under self
        weight, `fea.gravity.settle`'s).

    Returns
    -------
    statuses : list of LevelStatus
        One per requested level; levels after a failure have ``converged=False`` and a cause.
    states : list of ndarray
        Full DOF vectors (`TLModel.full`) of the converged levels (the first ones, in order).
    """
    jac = Jacobian(model, settings)
    names = tuple(model.prescribed_names)
    current = Load(0.0, tuple((n, 0.0) for n in names))
    x = model.zero_state() if x0 is None else x0
    history: list[tuple[float, NDArray]] = [(0.0, x)]  # (path parameter, state)
    s_path = 0.0
    step_pa = settings.first_step_pa
    stale = False  # the last increment re-assembled the tangent
    statuses: list[LevelStatus] = []
    states: list[NDArray] = []
    failure = ""
    try:
        for index, target in enumerate(levels):
            if failure:
                statuses.append(LevelStatus(target.pressure_pa, False, 0, np.nan, 0.0, 0,
                                            f"not attempted: {failure}"))
                continue
            t0 = time.perf_counter()
            start, frac, n_it, n_inc, rel = current, 0.0, 0, 0, 0.0
            dp = abs(target.pressure_pa - start.pressure_pa)
            span = max(dp / settings.max_step_pa,
                       1.0 if target.prescribed_m != start.prescribed_m else 0.0)
            cause = ""
            while frac < 1.0 and span > 0.0:
                dfrac = step_pa / settings.max_step_pa / span
                finish = dfrac >= (1.0 - frac) * (1.0 - _FRAC_SLOP)  # no sliver left over
                if finish:
                    dfrac = 1.0 - frac
                trial_load = target if finish else start.lerp(target, frac + dfrac)
                s_new = s_path + dfrac * span
                if stale:  # the last increment needed a new tangent: so will this one
                    jac.ready = False
                # |R| is judged against the whole pressure load (against an increment's
                # out-of-balance force, a cut-back would tighten the tolerance with the step);
                # displacement-driven increments, against their out-of-balance force
                driven = trial_load.prescribed_m != current.prescribed_m
                # from rest (no state to extrapolate from), the tangent predictor too: the
                # tangent at rest under the new pressure is nearly singular for a slender body
                # (no stress yet balances the pressure's load stiffness), see the module notes
                first = settings.extrapolate and len(history) < 2
                predicted = (_tangent_predictor(model, jac, x, current, trial_load)
                             if driven or first else None)
                _set(model, trial_load)
                if predicted is not None:
                    guess, ref = predicted
                elif settings.extrapolate and len(history) >= 2:
                    guess = _extrapolate(history, s_new)
                else:
                    guess = x
                if not driven:
                    ref = model.pressure_load_norm(x)
                    if ref is None:
                        ref = _try(model, x)[1]
                ref = max(ref, 1e-300)
                before = jac.factorisations
                out = newton(model, guess, ref, settings, jac, polish=finish)
                stale = jac.factorisations > before
                if not out.converged and guess is not x and not (first and not driven):
                    # retry from the last state (not from rest: its tangent is the bad one)
                    out = newton(model, x, ref, settings, jac, polish=finish)
                n_it += out.iterations
                if out.converged:
                    x, s_path, rel = out.x, s_new, out.residual
                    frac = 1.0 if finish else frac + dfrac
                    history = [*history[-2:], (s_path, x)]
                    current, n_inc = trial_load, n_inc + 1
                    if out.iterations - out.polished <= _EASY_ITERATIONS:
                        step_pa = min(step_pa * settings.growth, settings.max_step_pa)
                    continue
                step_pa *= 0.5
                log.info("increment to %.4g MPa failed (%s); cutting back to %.4g MPa",
                         trial_load.pressure_pa / 1e6, out.cause, step_pa / 1e6)
                if step_pa < settings.min_step_pa:
                    cause = (f"{out.cause}; step fell below min_step_pa at "
                             f"{trial_load.pressure_pa / 1e6:.4g} MPa (last converged "
                             f"{current.pressure_pa / 1e6:.4g} MPa, residual {out.residual:.3g})")
                    break
            wall = time.perf_counter() - t0
            if cause:
                failure = cause
                _set(model, current)
                statuses.append(LevelStatus(target.pressure_pa, False, n_it, rel, wall, n_inc,
                                            cause))
                log.warning("level %d (%.4g MPa) failed: %s", index, target.pressure_pa / 1e6,
                            cause)
            else:
                statuses.append(LevelStatus(target.pressure_pa, True, n_it, rel, wall, n_inc))
                states.append(model.full(x))
                log.info("level %d: %.4g MPa in %d increments, %d Newton iterations, %.1f s",
                         index, target.pressure_pa / 1e6, n_inc, n_it, wall)
            if callback is not None:
                callback(index, statuses[-1])
    finally:
        log.debug("%d tangent factorisations", jac.factorisations)
        jac.release()
    return statuses, states
