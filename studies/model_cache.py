"""Trained models cached by content, trained in parallel: studies that resume.

A study trains one model per (fold, model entry, seed). Each such job has a key, the SHA-256 of
its training data (every array's bytes and shape), its model entry (name, kind, every
parameter), its seed and the package version (for an ensemble also the revision of its
interval's calibration rules, :data:`esn.conformal.CALIBRATION_REVISION`). The trained models
of a job live in ``CACHE/<key>/`` (``entry.json`` and the model files; an ``esn-tuned`` entry
also keeps its optuna ``tuning.db``), written as one folder that is swapped in whole
(:mod:`studies.atomic`): an entry is there complete or not at all. A study killed half-way
and run again finds the entries of the jobs that finished and trains only the others.

Missing jobs run in local worker processes (:func:`studies.pool.local_pool`, which die with
the study) when ``workers > 1``, else here one after another. Workers only write the cache;
the study reads every job's models back from it, so a model is used the same way whether it was
trained now, by a worker, or in an earlier run. A model trained by a worker is bit for bit the
one trained here: BLAS sums in an order that depends on its thread count (an ESN's predictions
differ in the 12th digit between 1 and 2 OpenBLAS threads, and a tuning can then pick another
trial), so a worker trains with this process's BLAS thread count, not the pool's one thread
per worker (2 workers x 2 threads on 2 cores oversubscribe a little; training is not PARDISO).
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import hashlib
import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from studies.surrogate_files import load_model_file, save_model_file
from studies.surrogates import ModelEntry, Surrogate, train_entry, with_protocol

__all__ = ["DEFAULT_MODEL_CACHE", "TrainJob", "data_hash", "load_entry", "train_jobs"]

logger = logging.getLogger(__name__)

DEFAULT_MODEL_CACHE = ".cache/study-models"
_ENTRY = "entry.json"
_FORMAT = 1


def data_hash(*groups: list[np.ndarray]) -> str:
    """SHA-256 (hex) of lists of arrays: every array's dtype, shape and bytes, in order."""
    h = hashlib.sha256()
    for arrays in groups:
        h.update(f"[{len(arrays)}]".encode())
        for a in arrays:
            a = np.ascontiguousarray(a)
            h.update(f"{a.dtype.str}{a.shape}".encode())
            h.update(a.tobytes())
    return h.hexdigest()


@dataclass(frozen=True)
class TrainJob:
    """One model entry to train on one fold's training sequences with one seed.

    Attributes
    ----------
    fold
        Label of the fold (for logs).
    entry
        What to train.
    seed
        Seed of the model.
    X, Y, T
        Training sequences: inputs (T_i, 2), tip (T_i, 3) mm, step times (T_i,) s.
    """

    fold: str
    entry: ModelEntry
    seed: int
    X: tuple[np.ndarray, ...]
    Y: tuple[np.ndarray, ...]
    T: tuple[np.ndarray, ...]

    @property
    def key(self) -> str:
        """Content hash of (data, model entry, seed, package version; for an ensemble also
        the calibration rules' revision, so that a changed rule recalibrates)."""
        from esn.conformal import CALIBRATION_REVISION

        spec = {"format": _FORMAT, "entry": self.entry.as_dict(), "seed": self.seed,
                "data": data_hash(list(self.X), list(self.Y), list(self.T)),
                "version": _package_version()}
        if self.entry.ensemble is not None:
            spec["calibration_revision"] = CALIBRATION_REVISION
        spec = json.dumps(spec, sort_keys=True, default=list)
        return hashlib.sha256(spec.encode()).hexdigest()[:24]

    @property
    def label(self) -> str:
        return f"{self.entry.name} ({self.fold}, seed {self.seed})"


@functools.cache
def _package_version() -> str:
    from studies.schema import software_versions

    return software_versions().get("spa-twin", "unknown")


def _store(job: TrainJob, folder: Path) -> float:
    """Train ``job`` and write its entry into ``folder`` (a staged, empty folder).

    Returns the wall time, s."""
    start = time.perf_counter()
    storage = f"sqlite:///{(folder / 'tuning.db').resolve()}" \
        if job.entry.kind == "esn-tuned" else None
    surrogates = train_entry(job.entry, job.X, job.Y, job.T, seed=job.seed, storage=storage)
    records, saved = [], {}
    for s in surrogates:
        weights = _weights_id(s.model)
        if weights not in saved:  # LSTM-A and LSTM-A-free share one network: save it once
            saved[weights] = save_model_file(s.model, folder, f"model{len(saved)}")
        records.append({"name": s.name, "file": saved[weights],
                        "needs_true_past": s.needs_true_past,
                        "protocol": getattr(s.model, "protocol", None),
                        "train_time_s": s.train_time_s, "info": s.info})
    (folder / _ENTRY).write_text(json.dumps(
        {"format": _FORMAT, "job": {"fold": job.fold, "seed": job.seed,
                                    "entry": job.entry.as_dict()},
         "surrogates": records}, indent=2, default=_jsonable))
    return time.perf_counter() - start


def _weights_id(model) -> int:
    """Equal for models that share their weights (an LSTM and its copy with another
    protocol share ``net_``)."""
    return id(getattr(model, "net_", model)) if hasattr(model, "protocol") else id(model)


def _jsonable(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, tuple | set):
        return list(obj)
    return str(obj)


def _blas_threads() -> int | None:
    """This process's BLAS thread count (None if no BLAS library is loaded)."""
    from threadpoolctl import threadpool_info

    counts = [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]
    return max(counts) if counts else None


def _train_into(job: TrainJob, cache_dir: str,
                blas_threads: int | None = None) -> tuple[str, float]:
    """Worker task: train ``job`` into its cache entry with ``blas_threads`` BLAS threads
    (None: as they are); returns (key, wall time s)."""
    import scipy.linalg  # noqa: F401 - load scipy's own OpenBLAS before the limit is set
    from threadpoolctl import threadpool_limits

    from studies.atomic import output_set

    key = job.key
    with threadpool_limits(blas_threads, user_api="blas"), output_set() as outs:
        wall = _store(job, outs.folder(Path(cache_dir) / key))
    return key, wall


def load_entry(folder: Path) -> list[Surrogate]:
    """The surrogates of one cache entry."""
    meta = json.loads((folder / _ENTRY).read_text())
    nets: dict[str, object] = {}
    out = []
    for r in meta["surrogates"]:
        if r["file"] not in nets:
            nets[r["file"]] = load_model_file(folder / r["file"])
        model = nets[r["file"]]
        if r["protocol"] is not None and model.protocol != r["protocol"]:
            model = with_protocol(model, r["protocol"])
        out.append(Surrogate(r["name"], model, needs_true_past=r["needs_true_past"],
                             train_time_s=r["train_time_s"], info=r["info"]))
    return out


def train_jobs(jobs: list[TrainJob], cache_dir: str | Path = DEFAULT_MODEL_CACHE, *,
               workers: int = 1) -> tuple[list[list[Surrogate]], dict[str, int]]:
    """Train the jobs whose entries are not cached yet and load every job's models.

    Parameters
    ----------
    jobs
        What to train.
    cache_dir
        The model cache folder (created if missing).
    workers
        Local worker processes for the missing jobs (1: here, one after another).

    Returns
    -------
    models, counts
        Per job, its surrogates; and ``{"jobs", "cached", "trained"}``.
    """
    cache = Path(cache_dir)
    keys = [j.key for j in jobs]
    missing = list({k: j for k, j in zip(keys, jobs, strict=True)
                    if not (cache / k / _ENTRY).is_file()}.items())
    counts = {"jobs": len(jobs), "cached": len(jobs) - len(missing), "trained": len(missing)}
    logger.info("models: %d job(s), %d cached, training %d", len(jobs), counts["cached"],
                len(missing))
    if workers > 1 and len(missing) > 1:
        from studies.pool import local_pool

        pool = local_pool(min(workers, len(missing)))
        try:
            threads = _blas_threads()
            futures = {pool.submit(_train_into, job, str(cache), threads): job
                       for _, job in missing}
            for fut in cf.as_completed(futures):
                key, wall = fut.result()
                logger.info("trained %s in %.1f s (worker) -> %s", futures[fut].label, wall,
                            key)
        finally:
            pool.shutdown(cancel_futures=True)
    else:
        for _, job in missing:
            key, wall = _train_into(job, str(cache))
            logger.info("trained %s in %.1f s -> %s", job.label, wall, key)
    return [load_entry(cache / k) for k in keys], counts
