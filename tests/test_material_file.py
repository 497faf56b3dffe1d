"""Material files and ``--material`` specs: presets, one record, several named records."""

from __future__ import annotations

import doctest
import json

import numpy as np
import pytest

import fea.material_file
from fea import presets
from fea.errors import MaterialError
from fea.material_file import CONSTANT_KEYS, load_material, material_record


def _write(path, data):
    path.write_text(json.dumps(data))
    return path


def test_doctests():
    assert doctest.testmod(fea.material_file).failed == 0


@pytest.mark.parametrize("name", presets.__all__)
def test_every_preset_loads_by_name(name):
    mat, info = load_material(name)
    assert mat is getattr(presets, name)
    assert info["name"] == name and info["source"] == "preset" and info["density_kg_m3"] is None


def test_a_minimal_file_gives_the_same_material_and_hash(tmp_path):
    record = {k: v for k, v in material_record(presets.TPU_95A).items() if k in CONSTANT_KEYS}
    path = _write(tmp_path / "mine.json", {**record, "density_kg_m3": 1210.0})
    mat, info = load_material(str(path))
    assert mat == presets.TPU_95A and mat.content_hash() == presets.TPU_95A.content_hash()
    assert info["name"] == "mine" and info["density_kg_m3"] == 1210.0
    assert info["source"] == f"{path}:mine"


def test_named_records_need_a_name_when_there_are_several(tmp_path):
    path = _write(tmp_path / "fits.json", {"soft": material_record(presets.TPU_85A_NINJAFLEX),
                                           "hard": material_record(presets.TPU_95A_OVERTURE)})
    assert load_material(f"{path}:hard")[0] == presets.TPU_95A_OVERTURE
    with pytest.raises(MaterialError, match=r"holds several materials; .*one of soft, hard"):
        load_material(str(path))
    with pytest.raises(MaterialError, match=r"has no material 'medium'; .*one of soft, hard"):
        load_material(f"{path}:medium")
    one = _write(tmp_path / "one.json", {"soft": material_record(presets.TPU_85A_NINJAFLEX)})
    mat, info = load_material(str(one))
    assert mat == presets.TPU_85A_NINJAFLEX and info["name"] == "soft"


def _record(**change):
    record = material_record(presets.TPU_95A)
    record.update(change)
    return {k: v for k, v in record.items() if v is not None}


@pytest.mark.parametrize(("record", "match"), [
    (_record(c20_mpa=None), r"missing c20_mpa; a material record needs c10_mpa, c01_mpa"),
    (_record(c20_mpaa=0.1), r"unknown key 'c20_mpaa' looks like a material constant"),
    (_record(bulk_modulus=900.0), r"unknown key 'bulk_modulus' looks like"),
    (_record(c10_mpa="1.0"), r"c10_mpa must be a finite number, got '1.0'"),
    (_record(density_kg_m3=1.21), r"density_kg_m3 must be in \[100, 20000\] kg/m\^3"),
    (_record(schema="spatwin-design"), r"'schema' must be 'spatwin-material'"),
    (_record(version=7), r"version 7 is not supported"),
    (_record(c20_mpa=-0.5), r"Drucker-unstable.*stable only for stretches in"),
    (_record(c10_mpa=-3.0, c01_mpa=1.0), r"initial shear modulus"),
])
def test_bad_records_are_refused_naming_the_file(tmp_path, record, match):
    path = _write(tmp_path / "m.json", record)
    with pytest.raises(MaterialError, match=match):
        load_material(str(path))
    with pytest.raises(MaterialError, match=r"m\.json"):
        load_material(str(path))


def test_neither_a_preset_nor_a_file_lists_the_presets(tmp_path):
    with pytest.raises(MaterialError, match=r"'TPU_96A': neither a preset of fea.presets "
                                            r"\(PROTOTYPE_TPU, .*TPU_95A"):
        load_material("TPU_96A")
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    with pytest.raises(MaterialError, match="bad.json: not a JSON material file"):
        load_material(str(bad))
    empty = _write(tmp_path / "empty.json", {"a": 1})
    with pytest.raises(MaterialError, match="empty.json: no material record in it"):
        load_material(str(empty))
    one = _write(tmp_path / "one.json", material_record(presets.TPU_95A))
    with pytest.raises(MaterialError, match="holds one material, not named records"):
        load_material(f"{one}:x")


def test_the_shipped_fits_file_is_a_material_file():
    """``fea/tpu_fits.json`` (written by fit-material) gives the presets (rounded to 6
    significant digits there)."""
    from pathlib import Path

    path = Path(fea.material_file.__file__).with_name("tpu_fits.json")
    mat, info = load_material(f"{path}:sainsmart-tpu-95a")
    np.testing.assert_allclose(mat.constants_pa, presets.TPU_95A_SAINSMART.constants_pa,
                               rtol=1e-5)
    assert info["content_hash"] == mat.content_hash() != presets.TPU_95A.content_hash()
    assert info["metadata"]["rmse_mpa"] < 1e-4
    with pytest.raises(MaterialError, match="one of sainsmart-tpu-95a, overture-tpu-95a"):
        load_material(str(path))


def _round_trip_files(tmp_path):
    from geometry import SPADesign
    from geometry.design_file import write_design

    design = SPADesign(theta_deg=60.0, length_mm=150.0, n_chambers=14)
    design_path = write_design(design, tmp_path / "spa.json")
    material_path = tmp_path / "fits.json"
    material_path.write_text(json.dumps({"mine": material_record(presets.TPU_85A_NINJAFLEX),
                                         "other": material_record(presets.TPU_95A)}))
    return design, design_path, f"{material_path}:mine"


def test_design_and_material_files_give_the_parametric_curve_key(tmp_path):
    """Through the files, the curve cache key is the parametric path's: the same curve."""
    from fea import SolverSettings
    from fea.curve import curve_key, curve_pressures_mpa
    from geometry import MeshSettings
    from geometry.design_file import read_design

    design, design_path, spec = _round_trip_files(tmp_path)
    levels = curve_pressures_mpa(0.6, 0.05)
    via_files = curve_key(read_design(design_path), load_material(spec)[0], MeshSettings(),
                          SolverSettings(), levels)
    direct = curve_key(design, presets.TPU_85A_NINJAFLEX, MeshSettings(), SolverSettings(),
                       levels)
    assert via_files == direct


@pytest.mark.slow
def test_fea_through_design_and_material_files_is_the_parametric_curve(tmp_path, capsys):
    """``spatwin fea --design FILE --material FILE:NAME`` against `fea.response_curve` of the
    same design and preset, coarse mesh, no cache between them: within 0.5 % (they are the
    same computation, so equal to round-off)."""
    import dataclasses

    from fea import ResponseCurve, SolverSettings, response_curve
    from geometry import MeshSettings
    from studies import cli

    design, design_path, spec = _round_trip_files(tmp_path)
    out = tmp_path / "fea"
    assert cli.main(["fea", "--design", str(design_path), "--material", spec, "--pmax", "0.3",
                     "--steps", "3", "--mesh-size", "8", "--no-vtu",
                     "--out", str(out), "--mesh-cache", str(tmp_path / "m1")]) == 0
    got = ResponseCurve.load(out / "tip_curve.parquet")
    mesh = dataclasses.replace(MeshSettings(), size_mm=8.0)
    want = response_curve(design, presets.TPU_85A_NINJAFLEX, 0.3, mesh, SolverSettings(),
                          step_mpa=0.1)
    travel_got = got.tip_mm[-1] - got.tip_mm[0]
    travel_want = want.tip_mm[-1] - want.tip_mm[0]
    assert np.linalg.norm(travel_got - travel_want) < 5e-3 * np.linalg.norm(travel_want)
    assert got.meta["material_source"]["name"] == "mine"
