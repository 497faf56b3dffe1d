"""The sfepy total-Lagrangian problem behind `fea.solve`, built once and evaluated many times.

Equations (reference configuration Ω, virtual fields v, q)::

    ∫ S_iso(u) : δE(v)  [+ ∫ -p J C^-1 : δE(v)  |  + ∫ K (J-1) J C^-1 : δE(v)]
        + π ∫_cavity J ν·F^-1·v dA - s ∫ ρ0 g·v dV = 0     (follower pressure π, dead body
                                                              force ρ0 g scaled by s)
    [ ∫ q (J - 1) + ∫ q p / K = 0 ]                          (mixed u-p only)

``S_iso`` comes from the material's sfepy term (`fea.terms`; in the mixed form one term holds
``S_iso - p J C^-1``, so the displacement block is integrated and assembled once). The cavity
term is sfepy's ``dw_tl_surface_traction`` with the identity as traction, scaled by the current
pressure through the term sign, so changing the load rebuilds nothing; the body force (sfepy's
``dw_volume_lvf``, per unit reference volume) is scaled the same way.
"""

from __future__ import annotations

import contextlib
import logging
import re
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from fea.assembly import CsrScatter
from fea.material import MooneyRivlin
from fea.meshdata import MeshData
from fea.settings import SolverSettings
from fea.terms import MR5_UP_TERM, sfepy_isochoric_terms

__all__ = ["COMPONENTS", "InvertedElementsError", "TLModel"]

log = logging.getLogger(__name__)

#: Displacement component letters and their sfepy indices.
COMPONENTS = {"x": 0, "y": 1, "z": 2}

#: Dunavant degree-4 rule on the unit triangle: (xi, eta), weights summing to 1/2.
_A, _B = 0.445948490915965, 0.091576213509771
_TRI_QP = np.array([[_A, _A], [1 - 2 * _A, _A], [_A, 1 - 2 * _A],
                    [_B, _B], [1 - 2 * _B, _B], [_B, 1 - 2 * _B]])
_TRI_W = 0.5 * np.array([0.223381589678011] * 3 + [0.109951743655322] * 3)


class InvertedElementsError(ValueError):
    """An element has ``det F <= 0`` at a quadrature point (sfepy's warp violation)."""


def _components(spec: str, where: str) -> list[int]:
    if not spec or any(c not in COMPONENTS for c in spec) or len(set(spec)) != len(spec):
        raise ValueError(f"{where} must be a non-empty string of distinct letters from 'xyz', "
                         f"got {spec!r}")
    return [COMPONENTS[c] for c in spec]


def _p2_shape(xi: NDArray, eta: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """6-node triangle shape functions and derivatives at points (n_qp,), vertex nodes first,
    then mid-edges (01, 12, 20). Returns N, dN/dxi, dN/deta, each (n_qp, 6)."""
    l0 = 1 - xi - eta
    n = np.stack([l0 * (2 * l0 - 1), xi * (2 * xi - 1), eta * (2 * eta - 1),
                  4 * l0 * xi, 4 * xi * eta, 4 * eta * l0], axis=1)
    dxi = np.stack([1 - 4 * l0, 4 * xi - 1, 0 * xi, 4 * (l0 - xi), 4 * eta, -4 * eta], axis=1)
    deta = np.stack([1 - 4 * l0, 0 * xi, 4 * eta - 1, -4 * xi, 4 * xi, 4 * (l0 - eta)], axis=1)
    return n, dxi, deta


@dataclass(frozen=True)
class _Load:
    pressure_pa: float
    prescribed_m: tuple[float, ...]


class TLModel:
    """A built sfepy problem with the residual and tangent as functions of the free DOFs.

    Parameters
    ----------
    data : MeshData
        The mesh.
    material : MooneyRivlin
    pressure_on : str or None
        Facet group loaded by the follower pressure (its facets must be on the boundary).
    fixed : dict of str to str
        Facet group -> constrained components (``"xyz"``, ``"x"``, ...), held at zero.
    prescribed : dict of str to str
        Facet group -> components with a prescribed displacement set per load (`set_load`).
    settings : SolverSettings
    body_force_n_m3 : array_like, shape (3,), optional
        Dead body force per unit reference volume (N/m^3), e.g. ``rho * g`` for self weight
        (`fea.gravity`); it acts in full (scale 1) until `set_body_force_scale` changes it.
    """

    def __init__(self, data: MeshData, material: MooneyRivlin, pressure_on: str | None,
                 fixed: dict[str, str], prescribed: dict[str, str],
                 settings: SolverSettings, *, body_force_n_m3: NDArray | None = None) -> None:
        from sfepy.base.base import output

        output.set_output(quiet=True)
        self.data = data
        self.material = material
        self.settings = settings
        self.pressure_on = pressure_on
        self.prescribed_names = tuple(prescribed)
        self._prescribed_values = dict.fromkeys(prescribed, 0.0)
        self._fixed = dict(fixed)
        self._prescribed_specs = dict(prescribed)
        self.body_force_n_m3 = (None if body_force_n_m3 is None
                                else np.asarray(body_force_n_m3, dtype=float).reshape(3))
        self._companion: TLModel | None = None
        self._pressure = 0.0
        self._body_scale = 1.0
        t0 = time.perf_counter()
        self._build(fixed, prescribed)
        #: Accumulated wall times (s) and counts of the expensive operations.
        self.timings = {"build_s": time.perf_counter() - t0, "residual_s": 0.0, "residuals": 0,
                        "tangent_s": 0.0, "tangents": 0}

    # ------------------------------------------------------------------ construction
    def _facet_ids(self, tris: NDArray) -> NDArray:
        key = np.sort(tris, axis=1) @ self._key_base
        pos = np.searchsorted(self._facet_keys_sorted, key)
        pos = np.minimum(pos, len(self._facet_keys_sorted) - 1)
        ok = self._facet_keys_sorted[pos] == key
        if not np.all(ok):
            raise ValueError(f"{int(np.sum(~ok))} facets of a group are not faces of the mesh")
        return self._facet_order[pos]

    def _region(self, name: str):
        from sfepy.discrete.common.region import Region

        if name in self._regions:
            return self._regions[name]
        facets = np.unique(self._facet_ids(self.data.facet_group(name)))
        region = Region.from_facets(facets, self.domain, name=f"g_{name}", kind="facet")
        region.finalize()
        self.domain.regions.append(region)
        self._regions[name] = region
        return region

    def _build(self, fixed: dict[str, str], prescribed: dict[str, str]) -> None:
        from sfepy.discrete import (
            Equation,
            Equations,
            FieldVariable,
            Function,
            Integral,
            Material,
            Problem,
        )
        from sfepy.discrete.conditions import Conditions, EssentialBC
        from sfepy.discrete.fem import FEDomain, Field, Mesh
        from sfepy.terms import Term

        s, d, mat = self.settings, self.data, self.material
        n_v = len(d.points_m)
        mesh = Mesh.from_data("spa", d.points_m, None, [d.tets], [np.zeros(len(d.tets), int)],
                              ["3_4"])
        self.domain = domain = FEDomain("domain", mesh)
        omega = domain.create_region("Omega", "all")
        cmesh = domain.cmesh
        cmesh.setup_connectivity(2, 0)
        conn = cmesh.get_conn(2, 0)
        facet_nodes = np.asarray(conn.indices).reshape(-1, 3)
        self._key_base = np.array([n_v * n_v, n_v, 1], dtype=np.int64)
        keys = np.sort(facet_nodes, axis=1).astype(np.int64) @ self._key_base
        self._facet_order = np.argsort(keys)
        self._facet_keys_sorted = keys[self._facet_order]
        self._regions: dict = {}

        field_u = Field.from_args("displacement", np.float64, "vector", omega,
                                  approx_order=s.order)
        u = FieldVariable("u", "unknown", field_u)
        v = FieldVariable("v", "test", field_u, primary_var_name="u")
        integral = Integral("i", order=s.quadrature_order)
        iso_strings, iso_values = sfepy_isochoric_terms(mat, integral="i", region="Omega",
                                                        v="v", u="u", material_name="solid")
        k = mat.bulk_modulus_pa
        solid = Material("solid", values={**iso_values, "K": k, "inv_k": 1.0 / k})
        equations = []
        if s.mixed:
            field_p = Field.from_args("pressure", np.float64, "scalar", omega, approx_order=1)
            p = FieldVariable("p", "unknown", field_p)
            q = FieldVariable("q", "test", field_p, primary_var_name="p")
            terms = [Term.new(f"{MR5_UP_TERM}(solid.mr5, v, u, p)", integral, omega, solid=solid,
                              v=v, u=u, p=p)]
            vol = (Term.new("dw_tl_volume(q, u)", integral, omega, q=q, u=u)
                   - Term.new("dw_integrate(q)", integral, omega, q=q)
                   + Term.new("dw_dot(solid.inv_k, q, p)", integral, omega, solid=solid, q=q,
                              p=p))
        else:
            terms = [Term.new(re.sub(r"\.i\.Omega\(", "(", t), integral, omega, solid=solid,
                              v=v, u=u) for t in iso_strings]
            terms.append(Term.new("dw_tl_bulk_penalty(solid.K, v, u)", integral, omega,
                                  solid=solid, v=v, u=u))
        self._traction = None
        if self.pressure_on is not None:
            surf_integral = Integral("is", order=max(2, 2 * s.order))
            self._traction = Term.new("dw_tl_surface_traction(v, u)", surf_integral,
                                      self._region(self.pressure_on), v=v, u=u)
            self._traction.sign = 0.0
            terms.append(self._traction)
        self._body = None
        if self.body_force_n_m3 is not None:
            load = Material("load", values={"f": self.body_force_n_m3.reshape(3, 1)})
            self._body = Term.new("dw_volume_lvf(load.f, v)", integral, omega, load=load, v=v)
            self._body.sign = -1.0  # an applied load: minus on the residual's side
            terms.append(self._body)
        balance = terms[0]
        for t in terms[1:]:
            balance = balance + t
        equations.append(Equation("balance", balance))
        if s.mixed:
            equations.append(Equation("volume", vol))

        ebcs = []
        for name, spec in fixed.items():
            comps = _components(spec, f"fixed[{name!r}]")
            ebcs.append(EssentialBC(f"fix_{name}", self._region(name),
                                    {f"u.{c}": 0.0 for c in comps}))
        for name, spec in prescribed.items():
            comps = _components(spec, f"prescribed[{name!r}]")

            def value(ts, coors, bc=None, problem=None, _name=name):
                return np.full(len(coors), self._prescribed_values[_name])

            fun = Function(f"disp_{name}", value)
            ebcs.append(EssentialBC(f"pre_{name}", self._region(name),
                                    {f"u.{c}": fun for c in comps}))

        self.problem = pb = Problem("tl", equations=Equations(equations), active_only=True)
        pb.set_bcs(ebcs=Conditions(ebcs))
        pb.time_update()
        pb.update_materials()
        self.evaluator = pb.get_evaluator()
        self._stress_cached_terms = [t for eq in pb.equations for t in eq.terms
                                     if hasattr(t, "stress_cache")]
        self.evaluator.assemble = CsrScatter()
        variables = pb.get_variables()
        variables.init_state()
        self._full0 = variables().copy()
        self.n_free = len(pb.equations.reduce_vec(self._full0))
        self.n_dofs_total = len(self._full0)
        self._u_slice = variables.di.indx["u"]
        self.residual_scale = np.ones(self.n_free)
        #: Row signs that make the tangent symmetric (`fea.linsolvers`): -1 on the pressure rows.
        self.row_signs = np.ones(self.n_free)
        if s.mixed:
            # volume rows (m^3) -> force: times mu / h with h the typical element size (a volume
            # error dJ is undone by a displacement ~dJ h, costing a force ~mu dJ h^2; weighting
            # by K instead would let the harmless O(strain^2) constraint error of a Newton
            # step from rest dominate the norm and stall the line search)
            p_rows = pb.equations.variables.adi.indx["p"]
            self.row_signs[p_rows] = -1.0
            self.residual_scale[p_rows] = (mat.shear_modulus_pa
                                           / (d.volume_m3() / len(d.tets)) ** (1.0 / 3.0))
        for field in pb.fields.values():
            # sfepy's family data (F, C, J per quadrature point) asks for the *saved*
            # reference mapping (`Field.mappings0`), which nothing saves in a total-Lagrangian
            # problem, so every residual and tangent rebuilt it (theta = 90 large-bending
            # mesh: residual 0.16 -> 0.06 s, tangent 1.37 -> 1.00 s; bench_fea_evaluation.py);
            # the reference configuration never moves here, so the saved mappings are the
            # current ones
            field.mappings0 = field.mappings
        self._field_u = field_u
        self._node_tree = cKDTree(field_u.get_coor())
        self._tip = None
        self._cavity = None
        log.debug("built TL problem: %d free DOFs (%d total)", self.n_free, self.n_dofs_total)

    # ------------------------------------------------------------------ load and state
    def set_load(self, pressure_pa: float, prescribed_m: dict[str, float] | None = None) -> None:
        """Set the cavity pressure (Pa) and the prescribed displacements (m) of the next solves."""
        self._pressure = float(pressure_pa)
        if self._traction is not None:
            self._traction.sign = self._pressure
        if prescribed_m:
            changed = False
            for name, val in prescribed_m.items():
                if name not in self._prescribed_values:
                    raise ValueError(f"prescribed group {name!r} was not declared; declared: "
                                     f"{sorted(self._prescribed_values)}")
                changed |= self._prescribed_values[name] != float(val)
                self._prescribed_values[name] = float(val)
            if changed:
                self.problem.time_update()

    def set_body_force_scale(self, scale: float) -> None:
        """Scale the body force (1: in full, 0: off) of the next solves; no-op without one."""
        self._body_scale = float(scale)
        if self._body is not None:
            self._body.sign = -self._body_scale

    def zero_state(self) -> NDArray:
        """Free-DOF vector (n_free,) of the undeformed state."""
        return np.zeros(self.n_free)

    def full(self, x: NDArray) -> NDArray:
        """Full DOF vector with the current essential boundary values."""
        return self.problem.equations.make_full_vec(x)

    def residual(self, x: NDArray) -> NDArray:
        """Residual (n_free,) in N (displacement rows) and m^3 (pressure rows).

        Raises
        ------
        InvertedElementsError
            If an element is inverted at ``x``.
        """
        with self._evaluating("residual_s", "residuals"):
            return self.evaluator.eval_residual(x)

    @contextlib.contextmanager
    def _evaluating(self, timer: str, counter: str | None = None):
        """Time an sfepy evaluation into ``timings[timer]`` (and count it in
        ``timings[counter]``); sfepy's inverted-element error becomes InvertedElementsError."""
        t0 = time.perf_counter()
        try:
            yield
        except ValueError as exc:
            if "warp" in str(exc):
                raise InvertedElementsError("inverted elements (det F <= 0)") from exc
            raise
        finally:
            self.timings[timer] += time.perf_counter() - t0
            if counter is not None:
                self.timings[counter] += 1

    def pressure_load_norm(self, x: NDArray) -> float | None:
        """Scaled norm of the whole cavity-pressure load (N) at the current pressure, on the
        configuration ``x``: the reference for the convergence test of a pressure increment.
        Evaluates the cavity term only; ``None`` if there is none or the pressure is zero."""
        if self._traction is None or self._pressure == 0.0:
            return None
        with self._evaluating("residual_s"):
            r = self.evaluator.eval_residual(x, select_term=lambda t: t is self._traction)
        return float(np.linalg.norm(r * self.residual_scale))

    def tangent(self, x: NDArray) -> sp.csr_matrix:
        """Tangent matrix (n_free, n_free) at ``x`` (CSR; sfepy's one matrix, refilled by the
        next call: copy it to keep it).

        sfepy's TL terms build the geometric stiffness from the stress they cached at the last
        residual evaluation, which after a rejected Newton step or a line search was at another
        state: the caches are dropped so that each term recomputes its stress at ``x``."""
        for term in self._stress_cached_terms:
            term.stress_cache = None
        with self._evaluating("tangent_s", "tangents"):
            return self.evaluator.eval_tangent_matrix(x)

    # ------------------------------------------------------------------ outputs
    def nodal_displacement(self, full: NDArray) -> NDArray:
        """Displacement (n_field_nodes, 3) in m at the field's nodes, from a full DOF vector."""
        return full[self._u_slice].reshape(-1, 3)

    def edge_operator(self, edges: NDArray) -> sp.csr_matrix:
        """Sparse map (n_edges, n_field_nodes) from field nodes to values at edge midpoints.

        ``edges`` (n, 2) holds solver vertex pairs; equal pairs mean the vertex itself.
        """
        edges = np.asarray(edges, dtype=np.int64)
        pts = self.data.points_m
        n = len(edges)
        same = edges[:, 0] == edges[:, 1]
        rows, cols, vals = [np.flatnonzero(same)], [edges[same, 0]], [np.ones(int(same.sum()))]
        mid = np.flatnonzero(~same)
        if self.settings.order == 2:
            dist, idx = self._node_tree.query(0.5 * (pts[edges[mid, 0]] + pts[edges[mid, 1]]))
            scale = np.ptp(pts, axis=0).max()
            if len(mid) and dist.max() > 1e-9 * scale:
                raise ValueError("an input mid-side node matches no quadratic field node")
            rows.append(mid), cols.append(idx), vals.append(np.ones(len(mid)))
        else:
            rows += [mid, mid]
            cols += [edges[mid, 0], edges[mid, 1]]
            vals += [np.full(len(mid), 0.5)] * 2
        n_nodes = self._field_u.n_nod
        return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(n, n_nodes))

    def _six_node_operator(self, tris: NDArray) -> sp.csr_matrix:
        edges = np.concatenate([tris[:, [0, 0]], tris[:, [1, 1]], tris[:, [2, 2]],
                                tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
        return self.edge_operator(edges)

    def tip_position(self, full: NDArray, group: str = "tip") -> NDArray:
        """Reference-area-weighted mean of the deformed positions over a facet group (m, (3,)).

        ``full`` is a full DOF vector (`full`).

        Exact for the quadratic field (the mean of a quadratic over a triangle is the mean of its
        mid-edge values)."""
        if self._tip is None or self._tip[0] != group:
            tris = self.data.facet_group(group)
            p = self.data.points_m[tris]
            area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
            ops = self._six_node_operator(tris)
            nf = len(tris)
            if self.settings.order == 2:
                w = np.concatenate([np.zeros(3 * nf), np.tile(area / 3, 3)])
            else:
                w = np.concatenate([np.tile(area / 3, 3), np.zeros(3 * nf)])
            weights = (sp.csr_matrix(w[None, :]) @ ops) / area.sum()
            centroid = (area[:, None] * p.mean(axis=1)).sum(axis=0) / area.sum()
            self._tip = (group, weights, centroid)
        _, weights, centroid = self._tip
        return centroid + np.asarray(weights @ self.nodal_displacement(full)).ravel()

    def _deformed_facets(self, full: NDArray | None, group: str) -> tuple[NDArray, NDArray]:
        """Positions and area vectors at the facet quadrature points of a group, deformed by the
        full DOF vector ``full`` (``None``: reference), as (quadratic, for P2) 6-node triangles
        with the body's outward normal.

        Returns ``pos`` (n_f, n_qp, 3) in m and ``da`` (n_f, n_qp, 3) in m^2: the outward
        normal times the area weight of each point (``sum(da)`` is ``∮ n da``)."""
        if self._cavity is None or self._cavity[0] != group:
            tris = self._outward(self.data.facet_group(group))
            self._cavity = (group, tris, self._six_node_operator(tris))
        _, tris, ops = self._cavity
        nf = len(tris)
        pts = self.data.points_m
        edges_x = np.concatenate([pts[tris[:, i]] for i in range(3)]
                                 + [0.5 * (pts[tris[:, i]] + pts[tris[:, (i + 1) % 3]])
                                    for i in range(3)])
        if full is not None:
            edges_x = edges_x + ops @ self.nodal_displacement(full)
        nodes = edges_x.reshape(6, nf, 3).transpose(1, 0, 2)  # (nf, 6, 3)
        n, dxi, deta = _p2_shape(_TRI_QP[:, 0], _TRI_QP[:, 1])
        pos = np.einsum("qa,fai->fqi", n, nodes)
        t1 = np.einsum("qa,fai->fqi", dxi, nodes)
        t2 = np.einsum("qa,fai->fqi", deta, nodes)
        return pos, np.cross(t1, t2) * _TRI_W[None, :, None]

    def cavity_volume(self, full: NDArray | None, group: str | None = None) -> float:
        """Volume (m^3) enclosed by a facet group, deformed by the full DOF vector ``full``
        (``None``: reference). Default group: the pressure group.

        ``V = -1/3 ∮ x·n da`` over the (quadratic, for P2) deformed facets with the body's
        outward normal. Exact for a closed surface; an opening that lies in a plane through the
        origin (the inlet on the clamped face x = 0) contributes nothing.
        """
        pos, da = self._deformed_facets(full, group or self.pressure_on)
        return float(-np.einsum("fqi,fqi->", pos, da) / 3.0)

    def pressure_resultant(self, full: NDArray) -> NDArray:
        """Resultant force (N, (3,)) of the current pressure on the deformed pressure group:
        ``-p ∫ n da`` with the body's outward normal, integrated on the deformed (quadratic)
        facets independently of the solver's pressure term. Zeros without a pressure group."""
        if self.pressure_on is None:
            return np.zeros(3)
        _, da = self._deformed_facets(full, self.pressure_on)
        return -self._pressure * da.sum(axis=(0, 1))

    def _outward(self, tris: NDArray) -> NDArray:
        """Reorder triangles so their normals point out of the body."""
        tets = self.data.tets
        faces = tets[:, [[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]]].reshape(-1, 3)
        key = np.sort(faces, axis=1).astype(np.int64) @ self._key_base
        order = np.argsort(key)
        tkey = np.sort(tris, axis=1).astype(np.int64) @ self._key_base
        pos = order[np.searchsorted(key[order], tkey)]
        owner = faces[pos]  # outward-numbered face of the owning tet
        pts = self.data.points_m
        n_owner = np.cross(pts[owner[:, 1]] - pts[owner[:, 0]], pts[owner[:, 2]] - pts[owner[:, 0]])
        n_tri = np.cross(pts[tris[:, 1]] - pts[tris[:, 0]], pts[tris[:, 2]] - pts[tris[:, 0]])
        flip = np.einsum("ij,ij->i", n_owner, n_tri) < 0
        out = tris.copy()
        out[flip, 1], out[flip, 2] = tris[flip, 2], tris[flip, 1]
        return out

    def reaction_force(self, full: NDArray, group: str) -> NDArray:
        """Sum of the internal minus applied nodal forces (N, (3,)) on the nodes of a facet
        group, at the full DOF vector ``full``: the force the supports exert on the body there.

        For a group with prescribed or fixed displacements this is the reaction force. It is
        the residual of a companion problem without any essential boundary condition (built on
        first use), so the reactions of every group come from one residual. A component that
        another group also constrains on some of these nodes is NaN (their shared nodes carry
        both reactions).
        """
        if self._companion is None:
            self._companion = TLModel(self.data, self.material, self.pressure_on, {}, {},
                                      self.settings, body_force_n_m3=self.body_force_n_m3)
        comp = self._companion
        comp.set_load(self._pressure)
        comp.set_body_force_scale(self._body_scale)
        # sfepy orders the unknowns (u, p) per problem, not always alike: map them by name
        mine = self.problem.equations.variables.di.indx
        theirs = comp.problem.equations.variables.di.indx
        comp_full = np.empty_like(full)
        for name, sl in mine.items():
            comp_full[theirs[name]] = full[sl]
        r = comp.residual(comp.problem.equations.reduce_vec(comp_full))
        var = comp.problem.get_variables()["u"]
        nodes = comp._field_u.get_dofs_in_region(comp._region(group), merge=True)
        rows = var.eq_map.eq[(3 * nodes[:, None] + np.arange(3)).ravel()].reshape(-1, 3)
        start = comp.problem.equations.variables.adi.indx["u"].start
        forces = r[start + rows].sum(axis=0)
        return np.where(self._shared_components(group, nodes), np.nan, forces)

    def _shared_components(self, group: str, nodes: NDArray) -> NDArray:
        """(3,) bool: components that a constrained group other than ``group`` holds on some
        of ``nodes``."""
        shared = np.zeros(3, dtype=bool)
        for name, spec in {**self._fixed, **self._prescribed_specs}.items():
            if name != group:
                theirs = self._field_u.get_dofs_in_region(self._region(name), merge=True)
                if np.intersect1d(nodes, theirs).size:
                    shared[_components(spec, name)] = True
        return shared
