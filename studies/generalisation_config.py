"""The generalisation study's configuration: what to train and score, and how to run.

:class:`GeneralisationConfig` is what :func:`studies.generalisation.run` takes; it is usually
read from a TOML file (:mod:`studies.study_config`, ``studies/configs/``). Every field is
checked when the configuration is made.

>>> cfg = GeneralisationConfig(models=(ModelEntry("ESN", "esn"),), mode="quick")
>>> len(cfg.thetas_deg), cfg.bench_profile, [e.name for e in cfg.model_entries]
(23, 'default', ['ESN'])
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from fea import SolverSettings
from geometry import MeshSettings, SPADesign
from studies.model_cache import DEFAULT_MODEL_CACHE
from studies.protocols import PROTOCOLS
from studies.study_sources import BENCH_PROFILES
from studies.surrogates import ModelEntry, SurrogateConfig

__all__ = ["MODES", "THETAS_DEG", "GeneralisationConfig"]

#: The source study's FEA angles, degrees: 35..145 every 5 deg. That is 23 angles; the study
#: speaks of 22 (it does not say which one it left out), so we score all 23.
THETAS_DEG = tuple(float(t) for t in range(35, 150, 5))
#: The study's modes (``[study] mode``): what the report header says the run is.
MODES = ("quick", "full")


@dataclass(frozen=True)
class GeneralisationConfig:
    """Everything the study needs; defaults reproduce the source study at full scale.

    Attributes
    ----------
    out_dir
        Report folder (tables, PNGs, report.md, models/).
    experiment_path
        A tidy dataset with a ``split`` column (``train``/``test``); None uses the shipped
        bench dataset of ``bench_profile``.
    bench_profile
        The shipped bench dataset to use when ``experiment_path`` is None: ``default`` or
        ``hard`` (:data:`studies.study_sources.BENCH_PROFILES`).
    mode
        ``quick`` (small budgets; ``description`` says what is cut), ``full`` (the source
        study's budgets) or None (not stated); printed in the report header.
    thetas_deg
        Angles of the FEA scoring, degrees.
    mesh, solver
        FEA mesh and solver settings (:class:`geometry.MeshSettings`,
        :class:`fea.SolverSettings`); their element orders must agree.
    cache_dir
        Cache of FEA curves (content-hashed; reruns reuse them).
    workers
        Local processes for the FEA sweep.
    surrogates
        Today's five models and their budgets (:class:`studies.surrogates.SurrogateConfig`),
        used when ``models`` is None.
    trajectory_thetas_deg
        Angles whose predicted vs simulated trajectories are plotted.
    progress
        Show progress bars.
    split_column
        Column of the recordings holding ``train``/``test`` per sequence.
    material
        The FEA material: a preset name of :mod:`fea.presets` or a material file
        (`fea.material_file.load_material`); None: ``fea.TPU_95A``, the default.
    design
        The actuator of the FEA scoring (:class:`geometry.SPADesign`; each scored angle
        replaces its theta); None: the default design.
    dask
        Dask scheduler address for the FEA sweep (None: local processes).
    models
        What to train, as model entries (None: ``surrogates.entries()``).
    seeds
        Seeds; every model is trained once per seed (None: ``(surrogates.seed,)``).
    protocol, n_printed
        Which angles train and which are scored (:mod:`studies.protocols`); ``n_printed``
        gives the subset sizes of the ``n-printed`` protocol.
    model_cache_dir
        Cache of trained models (:mod:`studies.model_cache`; reruns train only what is
        missing).
    description
        What this configuration is and what it cuts (printed in the report header).
    config_file
        The TOML file the configuration came from, if any (for the manifest).
    """

    out_dir: str = "out/generalisation"
    experiment_path: str | None = None
    bench_profile: str = "default"
    mode: str | None = None
    thetas_deg: tuple[float, ...] = THETAS_DEG
    mesh: MeshSettings = field(default_factory=MeshSettings)
    solver: SolverSettings = field(default_factory=SolverSettings)
    cache_dir: str = ".cache/fea-curves"
    workers: int = 1
    surrogates: SurrogateConfig = field(default_factory=SurrogateConfig)
    trajectory_thetas_deg: tuple[float, ...] = (50.0, 90.0, 135.0)
    progress: bool = True
    split_column: str = "split"
    material: str | None = None
    design: SPADesign | None = None
    dask: str | None = None
    models: tuple[ModelEntry, ...] | None = None
    seeds: tuple[int, ...] | None = None
    protocol: str = "printed-split"
    n_printed: tuple[int, ...] = ()
    model_cache_dir: str = DEFAULT_MODEL_CACHE
    description: str = ""
    config_file: str | None = None

    @classmethod
    def quick(cls, **overrides) -> GeneralisationConfig:
        """``studies/configs/quick.toml`` (what ``make run`` runs), with ``overrides``: small
        models, few tuning trials and epochs, minutes on 2 cores. The FEA keeps the default
        (locking-free) mesh and solver (its discretisation error:
        `studies.report_header.DEFAULT_MESH_ERROR`): the shipped bench dataset carries its nominal
        curves at all 23 angles solved with exactly these settings, so nothing is solved on a
        clean clone (see `studies.study_sources.fea_scoring_data`)."""
        from studies.study_config import config_path, load_config

        return load_config(config_path("quick"), **overrides)

    def __post_init__(self) -> None:
        if self.mesh.order != self.solver.order:
            raise ValueError(f"mesh.order ({self.mesh.order}) and solver.order "
                             f"({self.solver.order}) must agree")
        if not self.thetas_deg or not all(35.0 <= t <= 145.0 for t in self.thetas_deg):
            raise ValueError(f"thetas_deg must be angles in [35, 145], got {self.thetas_deg!r}")
        if self.protocol not in PROTOCOLS:
            raise ValueError(f"protocol must be one of {', '.join(PROTOCOLS)}, "
                             f"got {self.protocol!r}")
        names = [n for e in self.model_entries for n in _names(e)]
        if len(set(names)) != len(names):
            raise ValueError(f"model names must differ, got {names}")
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {self.workers}")
        if self.bench_profile not in BENCH_PROFILES:
            raise ValueError(f"bench_profile must be one of {', '.join(BENCH_PROFILES)}, "
                             f"got {self.bench_profile!r}")
        if self.experiment_path is not None and self.bench_profile != "default":
            raise ValueError(f"bench_profile {self.bench_profile!r} picks a shipped bench "
                             f"dataset, but a data path ({self.experiment_path}) is given too; "
                             "give one of them")
        if self.mode not in (None, *MODES):
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {self.mode!r}")

    @property
    def model_entries(self) -> tuple[ModelEntry, ...]:
        """What to train: ``models``, or today's five from ``surrogates``."""
        return self.surrogates.entries() if self.models is None else self.models

    @property
    def seed_list(self) -> tuple[int, ...]:
        """Seeds of the models: ``seeds``, or ``(surrogates.seed,)``."""
        return (self.surrogates.seed,) if self.seeds is None else self.seeds

    def to_dict(self) -> dict:
        """The configuration as plain data (for the report and metadata)."""
        out = dataclasses.asdict(self)
        del out["surrogates"]  # given as the models it makes
        out = {("data_path" if k == "experiment_path" else k): v for k, v in out.items()}
        out["models"] = [e.as_dict() for e in self.model_entries]
        out["seeds"] = list(self.seed_list)
        return out


def _names(entry: ModelEntry) -> list[str]:
    """The names of the surrogates an entry makes (an LSTM: one per protocol)."""
    if entry.kind == "lstm":
        return [f"{entry.name}-{p}" for p in entry.get("protocols")]
    return [entry.name]
