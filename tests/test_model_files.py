"""Tampered model files: every edit of a header field or an array either still loads or is
refused with a ModelFileError naming the file — never another exception."""

from __future__ import annotations

import json

import numpy as np
import pytest

from esn import ESN, PerAxisESN, WindowedLinear, load_model, save_model
from esn.errors import ModelFileError

BAD_VALUES = ["abc", -1, 0, None, 1e308, float("nan"), [], {}, True, 2.5]


@pytest.fixture(scope="module", params=["ESN", "PerAxisESN", "WindowedLinear"])
def saved(request, tmp_path_factory):
    rng = np.random.default_rng(0)
    X = [rng.uniform(size=(25, 2)) for _ in range(2)]
    Y = [rng.normal(size=(25, 3)) for _ in range(2)]
    model = {"ESN": ESN(n_reservoir=20, sparsity=0.5, feedback_scaling=0.1),
             "PerAxisESN": PerAxisESN([ESN(n_reservoir=10, sparsity=0.5)] * 3),
             "WindowedLinear": WindowedLinear(window=2)}[request.param].fit(X, Y)
    path = tmp_path_factory.mktemp("models") / f"{request.param}.npz"
    save_model(model, path)
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    return path, arrays, json.loads(arrays["__meta__"].tobytes())


def _fields(node, prefix=()):
    """Paths to every scalar field of a header dict."""
    for key, value in node.items():
        if isinstance(value, dict):
            yield from _fields(value, (*prefix, key))
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            for k, item in enumerate(value):
                yield from _fields(item, (*prefix, key, k))
        else:
            yield (*prefix, key)


def _loads_or_refuses(path):
    try:
        load_model(path)
    except ModelFileError as exc:
        assert str(path) in str(exc)


def test_every_header_field_edit_loads_or_is_refused(saved, tmp_path):
    path, arrays, meta = saved
    out = tmp_path / "edited.npz"
    for field in _fields(meta["model"]):
        for bad in BAD_VALUES:
            edited = json.loads(json.dumps(meta))
            node = edited["model"]
            for key in field[:-1]:
                node = node[key]
            node[field[-1]] = bad
            header = np.frombuffer(json.dumps(edited).encode(), dtype=np.uint8)
            np.savez(out, **{**arrays, "__meta__": header})
            _loads_or_refuses(out)


def test_every_array_edit_loads_or_is_refused(saved, tmp_path):
    path, arrays, _ = saved
    out = tmp_path / "edited.npz"
    for key in [k for k in arrays if k != "__meta__"]:
        a = arrays[key]
        for bad in (a[:-1], a.astype(np.int8), a.reshape(-1)[:0], np.full_like(a, np.nan)
                    if a.dtype.kind == "f" else a + 10**6, a.T, np.array("x")):
            np.savez(out, **{**arrays, key: bad})
            _loads_or_refuses(out)
        np.savez(out, **{k: v for k, v in arrays.items() if k != key})
        with pytest.raises(ModelFileError, match=key.replace(".", r"\.")):
            load_model(out)


def test_every_table_array_edit_loads_or_is_refused(tmp_path):
    from twin import ResponseTableSimulator
    from twin.errors import TableFileError

    p = np.linspace(0.0, 0.6, 5)
    tip = np.stack([np.c_[140 - p, 0 * p, -30 * p]] * 2)
    path = ResponseTableSimulator([60.0, 90.0], p, tip).save(tmp_path / "t.npz")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    out = tmp_path / "edited.npz"
    for key, a in arrays.items():
        for bad in (a[:-1] if a.ndim else a, a.astype(np.int8) if a.dtype.kind == "f" else a,
                    np.full_like(a, np.nan) if a.dtype.kind == "f" else np.array("{"), a[::-1]
                    if a.ndim else a, np.array("x"), np.zeros((2, 2))):
            np.savez(out, **{**arrays, key: bad})
            try:
                ResponseTableSimulator.load(out)
            except TableFileError as exc:
                assert str(out) in str(exc)


def test_every_lstm_config_edit_loads_or_is_refused(tmp_path):
    from esn.lstm import LSTMRegressor

    rng = np.random.default_rng(0)
    X = [rng.uniform(size=(15, 2)) for _ in range(2)]
    Y = [rng.normal(size=(15, 3)) for _ in range(2)]
    folder = LSTMRegressor("A", hidden_sizes=(3,), epochs=1, batch_size=8).fit(
        X, Y, [np.arange(15.0)] * 2).save(tmp_path / "lstm")
    config = json.loads((folder / "config.json").read_text())
    for section in ("params", "fitted"):
        for key in config[section]:
            for bad in ("abc", -1, None, [], {}):
                edited = json.loads(json.dumps(config))
                edited[section][key] = bad
                (folder / "config.json").write_text(json.dumps(edited))
                _loads_or_refuses(folder)
