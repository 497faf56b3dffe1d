"""Study configuration files: TOML in, a checked :class:`GeneralisationConfig` out.

A configuration names the data, the angles, the protocol, the models with their budgets, the
FEA settings and how to run (``studies/configs/`` ships ``paper.toml``, ``quick.toml``,
``hard.toml``, ``loao.toml`` and ``nprinted.toml``)::

    [study]
    description = "what this run is and what it cuts"
    mode = "quick"                     # quick | full (said in the report header)
    [data]
    path = "my_recordings.parquet"     # default: the shipped (synthetic) bench dataset
    bench_profile = "hard"             # or: the shipped hard bench (default | hard), no path
    split_column = "split"             # train / test per sequence
    [angles]
    score = "35:145:5"                 # FEA / bench-truth angles (or a list of degrees)
    trajectories = [50, 90, 135]       # angles of the trajectory plot
    [protocol]
    kind = "n-printed"                 # printed-split | leave-one-angle-out | n-printed
    n = [2, 3, 4]                      # subset sizes (n-printed only)
    [[models]]
    name = "ESN-fixed"
    kind = "esn"                       # one of studies.surrogates.KINDS
    params = { sizes = [100, 300], n_folds = 3 }
    ensemble = { members = 8, bootstrap = true }   # optional: a mean and a 90 % interval
    [design]                           # or, before the first table: design = "my-spa.json"
    base = "my-spa.json"               # a design file or a preset of geometry.presets
    length_mm = 160.0                  # any field of geometry.SPADesign but theta_deg
    [fea]
    mesh_size_mm = 4.0                 # also wall_size_mm, edge_size_mm, order, cache_dir
    material = "TPU_95A"               # a preset of fea.presets, or "fits.json:NAME"
    solver = { rtol = 1e-5 }           # any field of fea.SolverSettings
    [run]
    seeds = [42]
    workers = 2                        # FEA and model-training processes
    model_cache = ".cache/study-models"

Every section, key and value is checked: a wrong one is a :class:`studies.errors.ConfigError`
that names the file, the key and what is allowed (the CLI prints it in one line, exit 2).
Files named in it (data, design, material) are read relative to the working folder.

>>> cfg = load_config(config_path("quick"))
>>> cfg.protocol, cfg.mode, [e.name for e in cfg.model_entries][4:]
('printed-split', 'quick', ['ARX', 'ESN-table1', 'Hybrid', 'Hybrid-dynamic'])
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any

from studies.errors import ConfigError
from studies.protocols import PROTOCOLS
from studies.study_sources import BENCH_PROFILES
from studies.surrogates import KINDS, NOT_AVAILABLE, ModelEntry

__all__ = ["CONFIG_DIR", "config_path", "load_config", "parse_config"]

#: The shipped configurations (read beside this module).
CONFIG_DIR = Path(__file__).with_name("configs")

_SECTIONS = {
    "study": {"description", "mode"},
    "data": {"path", "split_column", "bench_profile"},
    "angles": {"score", "trajectories"},
    "protocol": {"kind", "n"},
    "models": None,  # an array of tables, checked entry by entry
    "design": None,  # a design spec (string) or a table, checked by _design
    "fea": {"mesh_size_mm", "wall_size_mm", "edge_size_mm", "order", "material", "cache_dir",
            "solver"},
    "run": {"seeds", "workers", "dask", "model_cache", "progress"},
}
_MODEL_KEYS = {"name", "kind", "params", "ensemble"}


def config_path(name: str) -> Path:
    """Path of a shipped configuration (``"paper"``, ``"quick"``, ``"loao"``)."""
    return CONFIG_DIR / f"{name}.toml"


class _Where:
    """Builds the one-line errors of one file."""

    def __init__(self, source: str) -> None:
        self.source = source

    def error(self, key: str, allowed: str, got: Any = ...) -> ConfigError:
        tail = "" if got is ... else f", got {got!r}"
        return ConfigError(f"{self.source}: {key} must be {allowed}{tail}")

    def table(self, data: Any, key: str) -> dict:
        if not isinstance(data, dict):
            raise self.error(key, "a table", data)
        return data

    @staticmethod
    def label(section: str) -> str:
        """``[run]`` for a section name; a label already in brackets as it is."""
        return section if section.startswith("[") else f"[{section}]"

    def known(self, table: dict, allowed: set[str], section: str) -> None:
        for k in table:
            if k not in allowed:
                raise ConfigError(f"{self.source}: {self.label(section)} has no key {k!r}; "
                                  f"allowed: {', '.join(sorted(allowed))}")

    def value(self, table: dict, key: str, section: str, kind: type | tuple, allowed: str,
              default: Any = None, ok=lambda v: True) -> Any:
        if key not in table:
            return default
        v = table[key]
        bad_bool = isinstance(v, bool) and bool not in (kind if isinstance(kind, tuple)
                                                        else (kind,))
        if bad_bool or not isinstance(v, kind) or not ok(v):
            raise self.error(f"{self.label(section)} {key}", allowed, v)
        return v


def _angles(w: _Where, v: Any, key: str) -> tuple[float, ...]:
    from studies.sweep import parse_thetas

    allowed = "'start:stop:step' or a list of angles in degrees, each in 35..145"
    try:
        values = parse_thetas(v) if isinstance(v, str) else [
            float(x) for x in v if isinstance(x, int | float) and not isinstance(x, bool)]
    except (TypeError, ValueError):
        raise w.error(key, allowed, v) from None
    if (not isinstance(v, str) and len(values) != len(v)) or not values or \
            not all(35.0 <= t <= 145.0 for t in values):
        raise w.error(key, allowed, v)
    return tuple(values)


def _ints(w: _Where, v: Any, key: str, low: int) -> tuple[int, ...]:
    if not isinstance(v, list) or not v or not all(
            isinstance(x, int) and not isinstance(x, bool) and x >= low for x in v):
        raise w.error(key, f"a non-empty list of integers >= {low}", v)
    return tuple(v)


def _model(w: _Where, i: int, raw: Any) -> ModelEntry:
    where = f"[[models]] #{i + 1}"
    m = w.table(raw, where)
    w.known(m, _MODEL_KEYS, where)
    name = w.value(m, "name", where, str, "a non-empty string", ok=lambda s: bool(s.strip()))
    if name is None:
        raise ConfigError(f"{w.source}: {where} needs a name")
    kind = m.get("kind")
    if kind in NOT_AVAILABLE:
        raise ConfigError(f"{w.source}: {where} ({name}) kind {kind!r}: "
                          f"{NOT_AVAILABLE[kind]}; use one of {', '.join(KINDS)}")
    if kind not in KINDS:
        raise w.error(f"{where} ({name}) kind", "one of " + ", ".join(KINDS), kind)
    params = w.table(m.get("params", {}), f"{where} ({name}) params")
    spec = KINDS[kind]
    checked = []
    for k, v in params.items():
        if k not in spec:
            raise ConfigError(f"{w.source}: {where} ({name}) params has no key {k!r} for kind "
                              f"{kind}; allowed: {', '.join(spec)}")
        try:
            checked.append((k, spec[k].check(v)))
        except ValueError as exc:
            raise w.error(f"{where} ({name}) params.{k}", str(exc), v) from None
    try:
        return ModelEntry(name, kind, tuple(checked), ensemble=m.get("ensemble"))
    except ValueError as exc:
        raise ConfigError(f"{w.source}: {where} ({name}) {exc}") from None


def _fea(w: _Where, fea: dict) -> dict:
    from fea import SolverSettings
    from geometry import MeshSettings

    w.known(fea, _SECTIONS["fea"], "fea")
    mesh, solver = MeshSettings(), SolverSettings()
    num = (int, float)
    size = w.value(fea, "mesh_size_mm", "fea", num, "a number > 0 (mm)", mesh.size_mm,
                   ok=lambda v: v > 0)
    wall = w.value(fea, "wall_size_mm", "fea", num, "a number > 0 (mm)", mesh.wall_size_mm,
                   ok=lambda v: v > 0)
    edge = w.value(fea, "edge_size_mm", "fea", num, "a number > 0 (mm)", mesh.edge_size_mm,
                   ok=lambda v: v > 0)
    order = w.value(fea, "order", "fea", int, "1 or 2", mesh.order, ok=lambda v: v in (1, 2))
    out = {"mesh": dataclasses.replace(mesh, size_mm=size, wall_size_mm=wall, edge_size_mm=edge,
                                       order=order),
           "cache_dir": w.value(fea, "cache_dir", "fea", str, "a folder path", None)}
    solver = dataclasses.replace(solver, order=order, mixed=order == 2)
    given = w.table(fea.get("solver", {}), "[fea] solver")
    fields = {f.name for f in dataclasses.fields(SolverSettings)}
    w.known(given, fields - {"order"}, "fea.solver")
    for k in given:
        default = getattr(solver, k)
        kind = (int, float) if isinstance(default, float) else type(default)
        w.value(given, k, "fea.solver", kind, f"a {type(default).__name__} like {default!r}")
    try:
        out["solver"] = dataclasses.replace(solver, **given)
    except ValueError as exc:
        raise ConfigError(f"{w.source}: [fea.solver] {exc}") from None
    material = w.value(fea, "material", "fea", str, "a preset name of fea.presets or a "
                       "material file", None)
    if material is not None:
        _check_material(w, material)
    out["material"] = material
    return out


def _check_material(w: _Where, spec: str) -> None:
    """Refuse a ``[fea] material`` that `fea.material_file.load_material` cannot read."""
    from fea import presets
    from fea.errors import MaterialError
    from fea.material_file import load_material

    try:
        load_material(spec)
    except MaterialError as exc:
        if Path(spec).is_file() or Path(spec.rpartition(":")[0]).is_file():
            raise ConfigError(f"{w.source}: [fea] material: {exc}") from None
        raise w.error("[fea] material", "one of " + ", ".join(presets.__all__) + " or a "
                      "material file (JSON of `spatwin fit-material`, FILE.json:NAME)",
                      spec) from None


def _design(w: _Where, raw: Any) -> Any:
    """The ``design`` of a configuration: a spec string (a design file or a preset) or a
    ``[design]`` table (``base`` spec and any SPADesign field but theta_deg); None if absent."""
    from geometry import SPADesign
    from geometry.design_file import load_design
    from geometry.errors import DesignError

    if raw is None:
        return None
    table = {"base": raw} if isinstance(raw, str) else w.table(raw, "[design]")
    fields = {f.name for f in dataclasses.fields(SPADesign)} - {"theta_deg"}
    w.known(table, {"base"} | fields, "design")
    base = w.value(table, "base", "design", str, "a design file or a preset of "
                   "geometry.presets", None)
    try:
        design = SPADesign() if base is None else load_design(base)
        return dataclasses.replace(design, **{k: v for k, v in table.items() if k != "base"})
    except (DesignError, OSError) as exc:
        raise ConfigError(f"{w.source}: [design] {exc}") from None


def parse_config(data: dict, source: str = "<config>", **overrides) -> Any:
    """A :class:`studies.generalisation.GeneralisationConfig` from parsed TOML ``data``.

    ``overrides`` replace fields of the result (e.g. ``out_dir``, ``progress``). Raises
    :class:`ConfigError` naming ``source``, the key and what is allowed.
    """
    from studies.generalisation_config import MODES, GeneralisationConfig

    w = _Where(source)
    w.known(data, set(_SECTIONS), "[top level]")
    sec = {k: w.table(data.get(k, {}), f"[{k}]") for k in _SECTIONS
           if k not in ("models", "design")}
    for k, table in sec.items():
        w.known(table, _SECTIONS[k], k)
    kw: dict[str, Any] = {"config_file": source}
    kw["description"] = w.value(sec["study"], "description", "study", str, "a string", "")
    kw["mode"] = w.value(sec["study"], "mode", "study", str, "one of " + ", ".join(MODES),
                         None, ok=lambda v: v in MODES)
    kw["bench_profile"] = w.value(sec["data"], "bench_profile", "data", str,
                                  "one of " + ", ".join(BENCH_PROFILES), "default",
                                  ok=lambda v: v in BENCH_PROFILES)
    kw["experiment_path"] = w.value(sec["data"], "path", "data", str, "a file path", None)
    kw["split_column"] = w.value(sec["data"], "split_column", "data", str, "a column name",
                                 "split")
    if "score" in sec["angles"]:
        kw["thetas_deg"] = _angles(w, sec["angles"]["score"], "[angles] score")
    if "trajectories" in sec["angles"]:
        kw["trajectory_thetas_deg"] = _angles(w, sec["angles"]["trajectories"],
                                              "[angles] trajectories")
    kind = w.value(sec["protocol"], "kind", "protocol", str,
                   "one of " + ", ".join(PROTOCOLS), "printed-split",
                   ok=lambda v: v in PROTOCOLS)
    kw["protocol"] = kind
    if "n" in sec["protocol"]:
        if kind != "n-printed":
            raise ConfigError(f"{source}: [protocol] n is for kind = 'n-printed' only (kind "
                              f"is {kind!r}); remove it")
        kw["n_printed"] = _ints(w, sec["protocol"]["n"], "[protocol] n", 1)
    elif kind == "n-printed":
        raise ConfigError(f"{source}: [protocol] kind = 'n-printed' needs n, a list of subset "
                          "sizes, e.g. n = [2, 3, 4]")
    models = data.get("models")
    if models is not None:
        if not isinstance(models, list) or not models:
            raise w.error("[[models]]", "one or more [[models]] tables", models)
        kw["models"] = tuple(_model(w, i, m) for i, m in enumerate(models))
    fea = _fea(w, sec["fea"])
    kw |= {k: v for k, v in fea.items() if v is not None}
    kw["design"] = _design(w, data.get("design"))
    run = sec["run"]
    if "seeds" in run:
        kw["seeds"] = _ints(w, run["seeds"], "[run] seeds", 0)
    kw["workers"] = w.value(run, "workers", "run", int, "an integer >= 1", 1,
                            ok=lambda v: v >= 1)
    kw["dask"] = w.value(run, "dask", "run", str, "a scheduler address like "
                         "'tcp://host:8786'", None, ok=lambda v: "://" in v)
    cache = w.value(run, "model_cache", "run", str, "a folder path", None)
    if cache is not None:
        kw["model_cache_dir"] = cache
    kw["progress"] = w.value(run, "progress", "run", bool, "true or false", True)
    kw |= overrides
    try:
        return GeneralisationConfig(**kw)
    except ValueError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def load_config(path: str | Path, **overrides) -> Any:
    """Read and check a study configuration file (see the module docstring)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text (UTF-8) file; give a TOML study "
                          "configuration") from None
    return parse_config(data, str(path), **overrides)
