"""Save/load of fitted models: identical predictions after a round trip, clear errors."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

from esn import ESN, PerAxisESN, WindowedLinear, load_model, save_model
from esn.io import FORMAT_NAME, FORMAT_VERSION


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(0)
    X = [rng.uniform(0, 1, (n, 2)) for n in (20, 35, 12)]
    Y = [np.cumsum(x, axis=0)[:, [0, 1, 0]] * 0.05 for x in X]
    return X, Y


@pytest.mark.parametrize(
    "model",
    [
        ESN(n_reservoir=40, feedback_scaling=0.4, leak_rate=0.6, bias=True, readout="1_u_x"),
        ESN(n_reservoir=30, dtype="float32"),
        PerAxisESN([ESN(n_reservoir=20, seed=k, sparsity=0.8) for k in range(3)]),
        WindowedLinear(window=4),
    ],
    ids=["esn-feedback", "esn-float32", "per-axis", "windowed-linear"],
)
def test_round_trip_predicts_identically(model, data, tmp_path):
    X, Y = data
    model.fit(X, Y)
    path = tmp_path / "model.npz"
    save_model(model, path)
    loaded = load_model(path)
    assert type(loaded) is type(model)
    assert loaded.get_params().keys() == model.get_params().keys()
    for a, b in zip(model.predict(X), loaded.predict(X), strict=True):
        np.testing.assert_array_equal(a, b)
    if isinstance(model, ESN):
        s1, y1 = model.step(model.initial_state(), X[0][0])
        s2, y2 = loaded.step(loaded.initial_state(), X[0][0])
        np.testing.assert_array_equal(y1, y2)
    assert not list(tmp_path.glob("*.tmp"))  # atomic write left no temporary file


def _write(path, meta, **arrays):
    arrays["__meta__"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    np.savez(path, **arrays)


def test_corrupt_file(data, tmp_path):
    path = tmp_path / "m.npz"
    save_model(ESN(n_reservoir=10).fit(*data), path)
    path.write_bytes(path.read_bytes()[:200])
    with pytest.raises(ValueError, match="not a readable .npz model file"):
        load_model(path)
    path.write_text("hello")
    with pytest.raises(ValueError, match="not a readable .npz model file"):
        load_model(path)


def test_newer_format_version(tmp_path):
    path = tmp_path / "m.npz"
    _write(path, {"format": FORMAT_NAME, "format_version": FORMAT_VERSION + 1, "model": {}})
    with pytest.raises(ValueError, match=f"format version {FORMAT_VERSION + 1}.*upgrade"):
        load_model(path)


def test_foreign_files(tmp_path):
    path = tmp_path / "other.npz"
    np.savez(path, weights=np.ones(3))
    with pytest.raises(ValueError, match="not a spa-twin model file"):
        load_model(path)
    _write(path, {"format": "someone-else", "format_version": 1})
    with pytest.raises(ValueError, match="not a spa-twin model file"):
        load_model(path)
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("__meta__.npy", b"garbage")
    with pytest.raises(ValueError, match="not a readable"):
        load_model(path)
    with pytest.raises(FileNotFoundError, match="no model file"):
        load_model(tmp_path / "missing.npz")


def test_missing_array_is_corrupt(data, tmp_path):
    path = tmp_path / "m.npz"
    save_model(ESN(n_reservoir=10).fit(*data), path)
    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files if k != "readout"}
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match="m.npz: array 'readout': missing"):
        load_model(path)


def test_unfitted_model_cannot_be_saved(tmp_path):
    with pytest.raises(ValueError, match="not fitted"):
        save_model(ESN(), tmp_path / "m.npz")

