"""The error path of issue 14: every bad input of the catalogue fails in one line.

Each case runs ``studies.cli.main(argv)`` and must return 2 (1 for a solver failure or a bug,
130 for Ctrl-C) with exactly one line on stderr, no traceback, naming the input (flag, file,
field) at fault. None of them meshes or solves: they are refused before any work.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from _cad_bodies import box, sphere, write_step

from esn import ESN, WindowedLinear, save_model
from studies import cli
from studies.errors import SolverFailure
from studies.schema import read_dataset, write_dataset

BENCH = Path(__file__).resolve().parents[1] / "studies" / "data" / "bench.parquet"
CURVES = BENCH.with_name("bench_curves.parquet")
SAINSMART = Path(__file__).resolve().parents[1] / "fea" / "data" / "sainsmart-tpu-95a.csv"


# ---------------------------------------------------------------------- fixtures
def _edit_npz(src: Path, dst: Path, edit) -> Path:
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files}
    edit(arrays)
    np.savez(dst, **arrays)
    return dst


def _edit_header(src: Path, dst: Path, edit) -> Path:
    def on_arrays(arrays):
        meta = json.loads(arrays["__meta__"].tobytes())
        edit(meta["model"])
        arrays["__meta__"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)

    return _edit_npz(src, dst, on_arrays)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Good inputs (model, table, run) and the catalogue's broken variants."""
    from studies.shipped import read_curves_table
    from twin import ResponseTableSimulator

    d = tmp_path_factory.mktemp("errors")
    rng = np.random.default_rng(0)
    X = [np.c_[rng.uniform(0.1, 0.6, (30, 1)), np.full((30, 1), math.radians(60))]
         for _ in range(3)]
    Y = [rng.normal(size=(30, 3)) for _ in range(3)]
    f = {"esn": d / "esn.npz", "linear": d / "linear.npz", "table": d / "table.npz"}
    save_model(ESN(n_reservoir=30, sparsity=0.8, seed=0).fit(X, Y), f["esn"])
    save_model(WindowedLinear(window=3).fit(X, Y), f["linear"])
    ResponseTableSimulator.from_curves(list(read_curves_table(CURVES).values())).save(
        f["table"])

    esn = f["esn"]
    f["leak_abc"] = _edit_header(esn, d / "leak.npz",
                                 lambda m: m["params"].__setitem__("leak_rate", "abc"))
    f["n_res_neg"] = _edit_header(esn, d / "nres.npz",
                                  lambda m: m["params"].__setitem__("n_reservoir", -1))
    f["readout_shape"] = _edit_npz(esn, d / "readout.npz",
                                   lambda a: a.__setitem__("readout", a["readout"][:, :-2]))
    f["nan_weights"] = _edit_npz(esn, d / "nan.npz",
                                 lambda a: a["W_in"].__setitem__((0, 0), np.nan))
    f["indptr"] = _edit_npz(esn, d / "indptr.npz",
                            lambda a: a.__setitem__("W.indptr", a["W.indptr"][:8]))
    f["model_truncated"] = d / "model_truncated.npz"
    f["model_truncated"].write_bytes(esn.read_bytes()[:500])
    f["table_truncated"] = d / "table_truncated.npz"
    f["table_truncated"].write_bytes(f["table"].read_bytes()[:300])
    f["table_no_tip"] = _edit_npz(f["table"], d / "table_no_tip.npz", lambda a: a.pop("tip_mm"))

    df, meta = read_dataset(BENCH)
    write_dataset(df, d / "run.csv", meta)
    text = (d / "run.csv").read_text()
    f["csv_truncated"] = d / "truncated.csv"
    f["csv_truncated"].write_text(text[: len(text) // 2])
    lines = text.splitlines()
    lines[5] += ",9"
    f["csv_extra_field"] = d / "extra.csv"
    f["csv_extra_field"].write_text("\n".join(lines) + "\n")

    f["fit_huge"] = d / "huge.csv"
    f["fit_huge"].write_text("stretch,true_stress_mpa\n"
                             + "".join(f"{1 + 0.1 * i},{1e30 * i}\n" for i in range(1, 10)))
    rows = SAINSMART.read_text().splitlines()
    rows[3] += ",7"
    f["fit_extra_field"] = d / "fit_extra.csv"
    f["fit_extra_field"].write_text("\n".join(rows) + "\n")
    f["fit_bom"] = d / "fit_bom.csv"
    f["fit_bom"].write_bytes(b"\xef\xbb\xbf" + SAINSMART.read_bytes())
    for name, build in (("box", box), ("sphere", sphere)):  # no cavity; no flat end face
        f[f"cad_{name}"] = d / f"{name}.step"
        write_step(f[f"cad_{name}"], build)
    f["cad_obj"] = d / "body.obj"
    f["cad_obj"].write_text("v 0 0 0\n")
    f["cad_bad"] = d / "bad.step"
    f["cad_bad"].write_text("ISO-10303-21;\nnot a STEP body\n")
    f["design_typo"] = d / "typo.json"
    f["design_typo"].write_text('{"schema": "spatwin-design", "lenght_mm": 160}')
    f["material_unstable"] = d / "unstable.json"
    f["material_unstable"].write_text(json.dumps(
        {"c10_mpa": 1.0, "c01_mpa": 0.3, "c20_mpa": -0.5, "c11_mpa": 0.0, "c02_mpa": 0.0,
         "bulk_modulus_mpa": 260.0}))
    f["fit_bad_mode"] = d / "fit_mode.csv"
    f["fit_bad_mode"].write_text("stretch,true_stress_mpa,mode\n1.2,1.0,uniaxial\n"
                                 "1.4,2.0,biaxial\n")
    f["out"] = d / "out"
    return f


@pytest.fixture(scope="module")
def lstm_files(files, tmp_path_factory):
    """``files`` plus a tiny LSTM folder and two broken copies (imports torch)."""
    from esn.lstm import LSTMRegressor

    d = tmp_path_factory.mktemp("lstm")
    rng = np.random.default_rng(1)
    X = [np.c_[rng.uniform(0.1, 0.6, (20, 1)), np.full((20, 1), 1.0)] for _ in range(2)]
    Y = [rng.normal(size=(20, 3)) for _ in range(2)]
    f = dict(files, lstm=d / "lstm")
    LSTMRegressor("A", hidden_sizes=(4,), epochs=1, batch_size=16).fit(
        X, Y, [np.arange(20.0)] * 2).save(f["lstm"])
    for name, edit in (("weights", lambda p: p.write_bytes(p.read_bytes()[:2000])),
                       ("config", lambda p: p.write_text('{"params": {'))):
        broken = d / f"lstm_{name}"
        shutil.copytree(f["lstm"], broken)
        edit(broken / ("weights.pt" if name == "weights" else "config.json"))
        f[f"lstm_{name}"] = broken
    return f


def _twin(f, model="esn", table="table", replay=BENCH, *extra):
    return ["twin", "--theta", "60", "--model", str(f[model]), "--replay", str(replay),
            "--table", str(f[table]), "--out", str(f["out"] / "twin"), "--no-progress", *extra]


def _cad(f, name):
    return ["geometry", "--cad", str(f[name]), "--out", str(f["out"] / "cad")]


def _run(capsys, argv):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _one_line_error(capsys, argv, *names, code=2):
    got, _, err = _run(capsys, argv)
    lines = err.strip().splitlines()
    assert got == code, err
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert lines[0].startswith(f"spatwin {argv[0]}: ")
    for name in names:
        assert str(name) in lines[0], (name, lines[0])
    return lines[0]


# ---------------------------------------------------------------------- the catalogue
CASES = {
    # accepted when it should not be
    "theta below the range": (lambda f: ["geometry", "--theta", "34.9"], ["--theta", "34.9"]),
    "theta above the range": (lambda f: ["geometry", "--theta", "145.1"], ["--theta", "145.1"]),
    "repeated angles": (lambda f: ["fea-dataset", "--thetas", "60,60,60", "--out",
                                   f["out"] / "d.parquet"], ["--thetas", "60 deg"]),
    "pressure past the material range": (
        lambda f: ["fea", "--pmax", "40", "--out", f["out"] / "fea"], ["--pmax 40", "4.2"]),
    "implausible stresses": (lambda f: ["fit-material", f["fit_huge"]],
                             ["huge.csv", "true_stress_mpa"]),
    "fit CSV row with an extra field": (lambda f: ["fit-material", f["fit_extra_field"]],
                                        ["fit_extra.csv", "row 4"]),
    "dataset CSV row with an extra field": (
        lambda f: _twin(f, replay=f["csv_extra_field"]), ["extra.csv", "line 6"]),
    # hangs
    "hopeless mesh size": (lambda f: ["geometry", "--mesh-size", "0.05"],
                           ["0.05 mm", "200,000", "--max-elements"]),
    # unclear messages
    "NaN pressure": (lambda f: ["fea-dataset", "--p-max", "nan", "--out",
                                f["out"] / "d.parquet"], ["--p-max", "'nan'"]),
    "NaN table pressure": (lambda f: ["twin", "--make-table", "--p-max", "nan"],
                           ["--p-max", "'nan'"]),
    "truncated CSV given to tune": (lambda f: ["tune", "--data", f["csv_truncated"]],
                                    ["truncated.csv", "line"]),
    "truncated dataset CSV": (lambda f: _twin(f, replay=f["csv_truncated"]),
                              ["truncated.csv", "line"]),
    "CSR row pointer of the wrong size": (lambda f: _twin(f, model="indptr"),
                                          ["indptr.npz", "W.indptr"]),
    "bad sequence list": (lambda f: _twin(f, "esn", "table", BENCH, "--sequences", "a,b"),
                          ["--sequences", "'a,b'"]),
    "zero steps": (lambda f: ["sequences", "--n-steps", "0", "--out", f["out"] / "s.csv"],
                   ["--n-steps", "'0'"]),
    # model and table files: corrupt, tampered or of the wrong kind
    "header leak_rate 'abc'": (lambda f: _twin(f, model="leak_abc"),
                               ["leak.npz", "model.params.leak_rate", "'abc'"]),
    "header n_reservoir -1": (lambda f: _twin(f, model="n_res_neg"),
                              ["nres.npz", "model.params.n_reservoir", "-1"]),
    "readout of the wrong shape": (lambda f: _twin(f, model="readout_shape"),
                                   ["readout.npz", "'readout'", "(3, 32)", "(3, 30)"]),
    "NaN weights": (lambda f: _twin(f, model="nan_weights"), ["nan.npz", "'W_in'", "NaN"]),
    "truncated model": (lambda f: _twin(f, model="model_truncated"),
                        ["model_truncated.npz", "not a readable .npz model file"]),
    "dataset given as the model": (lambda f: _twin(f, model="csv_truncated"),
                                   ["truncated.csv", "not a readable .npz model file"]),
    "WindowedLinear given to twin": (lambda f: _twin(f, model="linear"),
                                     ["linear.npz", "WindowedLinear", "--model"]),
    "truncated table": (lambda f: _twin(f, table="table_truncated"),
                        ["table_truncated.npz", "--make-table"]),
    "table missing an array": (lambda f: _twin(f, table="table_no_tip"),
                               ["table_no_tip.npz", "'tip_mm'"]),
    "model given as the table": (lambda f: _twin(f, table="esn"), ["esn.npz", "saved model"]),
    "no such model": (lambda f: ["compare", "--theta", "60", "--model", f["out"] / "none.npz"],
                      ["none.npz"]),
    # your own CAD (issue 16): refused before any meshing
    "CAD body without a cavity": (lambda f: _cad(f, "cad_box"),
                                  ["box.step", "no cavity found", "--clamp-plane", "'cavity'"]),
    "CAD body without a clamp face": (lambda f: _cad(f, "cad_sphere"),
                                      ["sphere.step", "no clamp face", "--clamp-plane x=VALUE"]),
    "CAD file of an unknown kind": (lambda f: _cad(f, "cad_obj"),
                                    ["body.obj", "'.obj'", ".step", ".stl", ".msh"]),
    "unreadable CAD file": (lambda f: _cad(f, "cad_bad"), ["bad.step", "not a readable STEP"]),
    "missing CAD file": (lambda f: ["geometry", "--cad", f["out"] / "none.step"],
                         ["none.step"]),
    # your own design and material (issue 16): refused before any meshing or solving
    "design file with an unknown key": (
        lambda f: ["geometry", "--design", f["design_typo"]],
        ["typo.json", "'lenght_mm'", "did you mean 'length_mm'", "valid keys"]),
    "infeasible design field": (lambda f: ["geometry", "--chamber-height-mm", "17"],
                                ["--chamber-height-mm", "chamber_height_mm", "(0, 16]"]),
    "negative design field": (lambda f: ["fea", "--length-mm", "-5", "--out", f["out"]],
                              ["--length-mm", "'-5'"]),
    "unknown design preset": (lambda f: ["fea-dataset", "--design", "huge", "--out",
                                         f["out"] / "d.parquet"], ["'huge'", "large-bending"]),
    "unknown material": (lambda f: ["fea", "--material", "TPU_96A", "--out", f["out"]],
                         ["'TPU_96A'", "fea.presets", "TPU_95A", "material file"]),
    "Drucker-unstable material file": (
        lambda f: ["fea-dataset", "--material", f["material_unstable"], "--out",
                   f["out"] / "d.parquet"], ["unstable.json", "Drucker-unstable", "stable"]),
    "material file of several fits without a name": (
        lambda f: ["twin", "--make-table", "--material", SAINSMART.parents[1] / "tpu_fits.json"],
        ["tpu_fits.json", "several materials", "sainsmart-tpu-95a"]),
    "fit CSV with an unknown mode": (lambda f: ["fit-material", f["fit_bad_mode"]],
                                     ["fit_mode.csv", "row 3", "'mode'", "'biaxial'",
                                      "equibiaxial"]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_catalogue_case_fails_in_one_line(case, files, capsys):
    argv, names = CASES[case]
    line = _one_line_error(capsys, argv(files), *names)
    assert ": error: " in line


LSTM_CASES = {
    "LSTM given to twin": ("lstm", ["lstm", "LSTMRegressor", "no online step"]),
    "LSTM with truncated weights.pt": ("lstm_weights", ["lstm_weights", "weights.pt"]),
    "LSTM with broken config.json": ("lstm_config", ["lstm_config", "config.json"]),
}


@pytest.mark.parametrize("case", list(LSTM_CASES))
def test_lstm_folder_case_fails_in_one_line(case, lstm_files, capsys):
    """An existing LSTM folder is read (never "no such model"), then refused for its fault."""
    model, names = LSTM_CASES[case]
    line = _one_line_error(capsys, _twin(lstm_files, model=model), *names)
    assert "no such model" not in line


def test_unreachable_dask_scheduler_fails_fast(files, capsys, monkeypatch):
    from studies.commands import fea_dataset

    monkeypatch.setattr(fea_dataset, "DASK_CONNECT_TIMEOUT_S", 0.5)
    _one_line_error(capsys, ["fea-dataset", "--dask", "tcp://127.0.0.1:9", "--thetas", "60",
                             "--out", files["out"] / "d.parquet",
                             "--cache-dir", files["out"] / "cache"],
                    "--dask tcp://127.0.0.1:9", "0.5 s")


def test_a_malformed_dask_address_is_refused_by_the_parser(files, capsys):
    _one_line_error(capsys, ["fea-dataset", "--dask", "127.0.0.1", "--out",
                             files["out"] / "d.parquet"], "--dask", "tcp://host:8786")


# ------------------------------------------------------ refused when it should not be
def test_fit_material_reads_an_excel_bom_csv(files, capsys):
    code, out, err = _run(capsys, ["fit-material", files["fit_bom"]])
    assert code == 0, err
    assert "fit_bom: c10=-1.21539 c01=5.26659" in out  # the constants of fea.presets


def test_import_reads_an_excel_bom_csv(tmp_path, capsys):
    src = tmp_path / "rec.csv"
    src.write_bytes(b"\xef\xbb\xbftime_s,pressure_mpa,x_mm,y_mm,z_mm\n"
                    b"0.0,0.1,139.0,0.1,-2.0\n1.5,0.3,138.0,0.2,-8.0\n")
    code, _, err = _run(capsys, ["import", src, "--theta", "60", "--out", tmp_path / "e.parquet"])
    assert code == 0, err
    df, _ = read_dataset(tmp_path / "e.parquet")
    assert len(df) == 2 and df["theta_deg"].eq(60.0).all()


# ---------------------------------------------------------------------- the error path itself
def _patched(monkeypatch, exc):
    from studies.commands import sequences

    def run(args):
        raise exc

    monkeypatch.setattr(sequences, "run", run)
    return ["sequences", "--out", "unused.csv"]


@pytest.mark.parametrize(("exc", "code", "text"), [
    (ValueError("--thing must be > 0"), 2, "error: --thing must be > 0"),
    (PermissionError(13, "Permission denied", "/ro/out.csv"), 2, "/ro/out.csv"),
    (SolverFailure("no equilibrium at 0.55 MPa"), 1, "solver failure: no equilibrium"),
    (KeyboardInterrupt(), 130, "interrupted"),
    (RuntimeError("a bug"), 1, "internal error: RuntimeError: a bug (rerun with -v"),
])
def test_every_failure_is_one_line_with_its_exit_code(monkeypatch, capsys, exc, code, text):
    _one_line_error(capsys, _patched(monkeypatch, exc), text, code=code)


def test_verbose_shows_the_traceback_then_the_line(monkeypatch, capsys):
    argv = _patched(monkeypatch, ValueError("--thing must be > 0"))
    code, _, err = _run(capsys, ["-v", *argv])
    assert code == 2 and "Traceback" in err
    assert err.strip().splitlines()[-1] == "spatwin sequences: error: --thing must be > 0"


# ---------------------------------------------------------------------- the library's errors
def test_drucker_unstable_constants_are_refused_with_the_stable_range():
    from fea.errors import MaterialError
    from fea.material import MooneyRivlin

    with pytest.raises(MaterialError, match=r"Drucker-unstable: .* on the equibiaxial path at "
                       r"stretch 0\.7; they are stable only for stretches in \[0\.926, 1\.09\], "
                       r"and must be for \[0\.7, 2\]"):
        MooneyRivlin.from_mpa(c10=2, c01=0.5, c20=-5)
    assert MooneyRivlin.from_mpa(c10=2, c01=0.5, c20=-5, stable_range=None).c20_pa == -5e6


def test_every_preset_is_stable():
    from fea import presets
    from fea.fit import stability_check

    for name in presets.__all__:
        assert stability_check(getattr(presets, name)) > 0, name


def test_element_estimate_matches_gmsh_where_the_elements_fit_in_the_walls():
    """2 mm mesh of theta = 60: gmsh made 35,423 tetra10 (benchmarks/RESULTS.md)."""
    from geometry import SPADesign
    from geometry.estimate import estimate_n_tets

    assert estimate_n_tets(SPADesign(theta_deg=60.0), 2.0) == pytest.approx(35_423, rel=0.02)


def test_pressure_limit_is_the_wall_membrane_stress_at_stretch_two():
    from fea.material import STABLE_STRETCH_RANGE
    from fea.presets import TPU_95A
    from fea.pressure_limit import max_pressure_mpa
    from geometry import SPADesign

    d = SPADesign(theta_deg=90.0)
    p = max_pressure_mpa(d, TPU_95A)
    sigma = p * (d.chamber_width_mm / 2) / d.wall_thickness_mm  # p r / t, MPa
    assert sigma == pytest.approx(TPU_95A.uniaxial_true_stress_pa(STABLE_STRETCH_RANGE[1]) * 1e-6)
    assert 0.6 < p  # the study's pressures stay inside
    # the mirror image has the same walls
    assert max_pressure_mpa(SPADesign(theta_deg=35.0), TPU_95A) == pytest.approx(
        max_pressure_mpa(SPADesign(theta_deg=145.0), TPU_95A))


def test_a_solver_failure_is_exit_1_in_one_line(tmp_path, capsys, monkeypatch):
    """``spatwin fea`` whose solve stops short (faked: no FEA) exits 1 with one stderr line."""
    from types import SimpleNamespace

    import fea
    import geometry

    failed = SimpleNamespace(converged=False, n_converged=0, failure="no equilibrium at 0.55 MPa",
                             summary=lambda: "0/12 levels")
    monkeypatch.setattr(geometry, "mesh_design",
                        lambda *a, **k: SimpleNamespace(meta={"n_tets": 1}))
    monkeypatch.setattr(fea, "solve", lambda *a, **k: failed)
    _one_line_error(capsys, ["fea", "--out", tmp_path / "fea", "--mesh-cache", tmp_path / "m"],
                    "solver failure: theta = 90 deg did not reach 0.6 MPa",
                    "no equilibrium at 0.55 MPa", code=1)
    assert not (tmp_path / "fea" / "tip_curve.parquet").exists()
