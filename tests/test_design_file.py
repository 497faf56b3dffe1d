"""Design files and the design flags: every SPADesign field from a file or the command line."""

from __future__ import annotations

import argparse
import dataclasses
import doctest
import json

import pytest

import geometry.design_file
from geometry import SPADesign
from geometry.design_file import (
    DESIGN_SCHEMA,
    design_fields,
    design_from_dict,
    read_design,
    write_design,
)
from geometry.errors import DesignError
from studies import cli
from studies.commands._args import add_design_arguments, design_from_args


def _parse(argv):
    parser = argparse.ArgumentParser()
    add_design_arguments(parser)
    return parser.parse_args([str(a) for a in argv])


def test_doctests():
    assert doctest.testmod(geometry.design_file).failed == 0


def test_every_field_has_a_flag_with_its_unit_but_theta():
    parser = argparse.ArgumentParser()
    add_design_arguments(parser)
    help_text = " ".join(parser.format_help().split())
    names = [f.name for f in dataclasses.fields(SPADesign)]
    assert [f.name for f in design_fields()] == names
    for name in names[1:]:
        assert f"--{name.replace('_', '-')}" in help_text
    assert "--theta-deg" not in help_text
    assert "(length_mm, mm; default 140)" in help_text
    assert "(n_chambers; default 13)" in help_text
    assert "Outer length along x (length_mm, mm; default 140)" in help_text
    descriptions = [f.description for f in design_fields()]
    assert len(set(descriptions)) == len(names)  # each field documented on its own line


def test_round_trip_of_every_field(tmp_path):
    design = SPADesign(theta_deg=60.0, length_mm=160.0, n_chambers=15, wall_thickness_mm=1.2,
                       chamber_height_mm=15.0)
    path = write_design(design, tmp_path / "d.json")
    data = json.loads(path.read_text())
    assert data["schema"] == DESIGN_SCHEMA and data["version"] == 1
    assert set(data) == {"schema", "version", *(f.name for f in dataclasses.fields(SPADesign))}
    back = read_design(path)
    assert back == design and back.content_hash() == design.content_hash()


def test_missing_fields_take_the_defaults():
    assert design_from_dict({"length_mm": 150}) == SPADesign(length_mm=150.0)
    assert design_from_dict({}) == SPADesign()


@pytest.mark.parametrize(("data", "match"), [
    ({"lenght_mm": 1}, r"unknown design key 'lenght_mm' \(did you mean 'length_mm'\?\); "
                       r"valid keys: schema, version, theta_deg, length_mm"),
    ({"colour": "red"}, r"unknown design key 'colour'; valid keys: schema"),
    ({"schema": "spatwin-material"}, r"'schema' must be 'spatwin-design'"),
    ({"version": 2}, r"version 2 is not supported"),
    ({"n_chambers": 2.5}, r"n_chambers must be an integer >= 1, got 2.5"),
    ({"length_mm": -1}, r"length_mm must be finite and > 0 mm, got -1"),
    ({"wall_thickness_mm": 12}, r"wall_thickness_mm must be < width_mm / 2 = 10"),
    ({"chamber_height_mm": 17}, r"chamber_height_mm must be in \(0, 16\]"),
    ({"n_chambers": 20}, r"n_chambers=20 .* 0.00 mm shear .* need length_mm >= 160"),
    ([1, 2], r"one JSON object"),
])
def test_bad_content_names_the_field_and_its_range(data, match):
    with pytest.raises(DesignError, match=match):
        design_from_dict(data, source="d.json")
    with pytest.raises(DesignError, match=r"^d\.json: "):
        design_from_dict(data, source="d.json")


def test_a_file_that_is_not_json_names_the_file(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{length_mm: 1}")
    with pytest.raises(DesignError, match="bad.json: not a JSON design file"):
        read_design(bad)


def test_flags_override_the_file_and_theta_overrides_both(tmp_path):
    path = write_design(SPADesign(theta_deg=60.0, length_mm=160.0, n_chambers=15),
                        tmp_path / "d.json")
    assert design_from_args(_parse([])) == SPADesign()
    assert design_from_args(_parse(["--design", path])) == read_design(path)
    got = design_from_args(_parse(["--design", path, "--length-mm", "170", "--n-chambers", "16"]))
    assert got == SPADesign(theta_deg=60.0, length_mm=170.0, n_chambers=16)
    assert design_from_args(_parse(["--design", path]), theta=120.0).theta_deg == 120.0


def test_an_infeasible_combination_names_the_flag_and_the_file(tmp_path):
    path = write_design(SPADesign(length_mm=160.0), tmp_path / "d.json")
    with pytest.raises(DesignError, match=r"--design .*d.json and --n-chambers: n_chambers=30"):
        design_from_args(_parse(["--design", path, "--n-chambers", "30"]))


def test_design_command_writes_the_template_and_variants(tmp_path, capsys):
    out = tmp_path / "spa.json"
    assert cli.main(["design", "--template", "--out", str(out)]) == 0
    assert read_design(out) == SPADesign()
    variant = tmp_path / "b.json"
    assert cli.main(["design", "--design", str(out), "--length-mm", "160", "--theta", "60",
                     "--out", str(variant)]) == 0
    assert read_design(variant) == SPADesign(theta_deg=60.0, length_mm=160.0)
    capsys.readouterr()
    assert cli.main(["design", "--length-mm", "150.5"]) == 0
    assert json.loads(capsys.readouterr().out)["length_mm"] == 150.5


def test_design_command_errors_are_one_line(tmp_path, capsys):
    assert cli.main(["design", "--template", "--length-mm", "160"]) == 2
    assert "--template writes the default design" in capsys.readouterr().err
    assert cli.main(["design", "--chamber-height-mm", "17"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "chamber_height_mm must be in (0, 16]" in err[0]


def test_design_takes_a_preset_name_too(tmp_path):
    from geometry.presets import design_preset

    got = design_from_args(_parse(["--design", "large-bending", "--n-chambers", "16"]), theta=60)
    assert got == design_preset("large-bending", theta_deg=60.0, n_chambers=16)
    with pytest.raises(DesignError, match=r"design 'large_bend': neither a design file nor "
                                          r"a preset of geometry.presets \(default, "):
        design_from_args(_parse(["--design", "large_bend"]))
    with pytest.raises(FileNotFoundError):
        design_from_args(_parse(["--design", tmp_path / "missing.json"]))


# ---------------------------------------------------------------- study configurations
GOOD_STUDY = {"angles": {"score": "35:145:55"},
              "models": [{"name": "ESN", "kind": "esn", "params": {"sizes": [50]}}]}


def test_a_study_configuration_carries_a_design(tmp_path):
    from geometry.presets import design_preset
    from studies.study_config import parse_config

    path = write_design(SPADesign(length_mm=160.0, n_chambers=15), tmp_path / "d.json")
    assert parse_config(GOOD_STUDY, "s.toml").design is None
    cfg = parse_config({**GOOD_STUDY, "design": str(path)}, "s.toml")
    assert cfg.design == read_design(path)
    cfg = parse_config({**GOOD_STUDY, "design": {"base": "large-bending", "n_chambers": 16}},
                       "s.toml")
    assert cfg.design == design_preset("large-bending", n_chambers=16)
    assert cfg.to_dict()["design"]["n_chambers"] == 16  # into the manifest and config hash
    cfg = parse_config({**GOOD_STUDY, "design": {"length_mm": 150}}, "s.toml")
    assert cfg.design == SPADesign(length_mm=150.0)


@pytest.mark.parametrize(("design", "match"), [
    ({"theta_deg": 60}, r"s.toml: \[design\] has no key 'theta_deg'; allowed: base, "),
    ({"length_mm": "long"}, r"s.toml: \[design\] length_mm must be a number, got 'long'"),
    ({"chamber_height_mm": 17}, r"s.toml: \[design\] chamber_height_mm must be in \(0, 16\]"),
    ({"base": "huge"}, r"s.toml: \[design\] design 'huge': neither a design file nor a preset"),
    (3, r"s.toml: \[design\] must be a table, got 3"),
])
def test_a_wrong_study_design_names_the_key(design, match):
    from studies.errors import ConfigError
    from studies.study_config import parse_config

    with pytest.raises(ConfigError, match=match):
        parse_config({**GOOD_STUDY, "design": design}, "s.toml")


def test_study_command_flags_override_the_configuration_design(tmp_path):
    from geometry.presets import DESIGN_PRESETS
    from studies.cli import build_parser
    from studies.commands.study import _config

    toml = tmp_path / "s.toml"
    toml.write_text('design = "large-bending"\n[angles]\nscore = "35:145:55"\n')
    args = build_parser().parse_args(["study", "run", str(toml), "--out", str(tmp_path / "o"),
                                      "--n-chambers", "15", "--material", "TPU_85A_NINJAFLEX"])
    cfg = _config(args)
    preset = DESIGN_PRESETS["large-bending"]
    assert cfg.design.n_chambers == 15 != preset["n_chambers"]
    assert cfg.design.wall_thickness_mm == preset["wall_thickness_mm"]
    assert cfg.material == "TPU_85A_NINJAFLEX"
    args = build_parser().parse_args(["study", "run", str(toml), "--out", str(tmp_path / "o")])
    assert _config(args).design.n_chambers == preset["n_chambers"]


# ---------------------------------------------------------------- the design reaches the FEA
@pytest.fixture()
def recorded(monkeypatch):
    """fea.response_curve replaced by the closed-form arc, recording (design, material)."""
    from _data_curves import ArcCurve, arc_curve

    import fea
    import fea.curve

    calls = []

    def record(design, material=None, p_max_mpa=0.6, mesh=None, solver=None, cache_dir=None):
        calls.append((design, material))
        return arc_curve(design, material=material, p_max_mpa=p_max_mpa, mesh=mesh,
                         solver=solver)

    monkeypatch.setattr(fea, "response_curve", record)
    monkeypatch.setattr(fea.curve, "response_curve", record)
    monkeypatch.setattr(fea.ResponseCurve, "load", ArcCurve.load)
    return calls


def _material_file(tmp_path):
    from fea.material_file import material_record
    from fea.presets import TPU_85A_NINJAFLEX

    path = tmp_path / "fits.json"
    path.write_text(json.dumps({"soft": material_record(TPU_85A_NINJAFLEX)}))
    return path, TPU_85A_NINJAFLEX


def test_fea_dataset_keys_its_cache_and_metadata_by_design_and_material(tmp_path, recorded):
    from studies.schema import read_dataset

    mat_path, soft = _material_file(tmp_path)
    common = ["fea-dataset", "--thetas", "60,90", "--cache-dir", str(tmp_path / "c"),
              "--no-progress"]
    assert cli.main([*common, "--out", str(tmp_path / "a.parquet")]) == 0
    assert cli.main([*common, "--out", str(tmp_path / "b.parquet"), "--length-mm", "150",
                     "--material", f"{mat_path}:soft"]) == 0
    (d60, m60), (d90, _), (e60, n60), (e90, _) = recorded
    assert (d60, d90) == (SPADesign(theta_deg=60.0), SPADesign())
    assert (e60, e90) == (SPADesign(theta_deg=60.0, length_mm=150.0),
                          SPADesign(theta_deg=90.0, length_mm=150.0))
    assert n60 == soft and m60 != soft
    assert len(list((tmp_path / "c").glob("curve-*.parquet"))) == 4  # four keys
    _, meta = read_dataset(tmp_path / "b.parquet")
    assert meta["design"]["length_mm"] == 150.0
    assert meta["material"]["c10_pa"] == soft.c10_pa
    assert meta["material_hash"] == soft.content_hash()


def test_bench_and_twin_table_solve_the_given_design(tmp_path, recorded):
    from geometry.presets import DESIGN_PRESETS
    from studies.schema import read_dataset

    mat_path, soft = _material_file(tmp_path)
    out = tmp_path / "bench.parquet"
    assert cli.main(["bench", "--out", str(out), "--cache-dir", str(tmp_path / "c"),
                     "--curve-thetas", "35:145:55", "--design", "large-bending",
                     "--material", str(mat_path), "--no-progress"]) == 0
    wall_mm = DESIGN_PRESETS["large-bending"]["wall_thickness_mm"]
    assert {d.wall_thickness_mm for d, _ in recorded} == {wall_mm}
    assert {m for _, m in recorded} == {soft}
    _, meta = read_dataset(out)
    assert meta["fea"]["design"]["wall_thickness_mm"] == wall_mm
    assert meta["regenerate"].endswith(f"--material {mat_path} --design large-bending")
    recorded.clear()
    assert cli.main(["twin", "--make-table", "--table", str(tmp_path / "t.npz"),
                     "--thetas", "60,90", "--cache-dir", str(tmp_path / "c"),
                     "--n-chambers", "12", "--material", str(mat_path), "--no-progress"]) == 0
    assert [(d.theta_deg, d.n_chambers, m) for d, m in recorded] == [(60.0, 12, soft),
                                                                     (90.0, 12, soft)]


def test_geometry_and_fea_mesh_the_given_design(tmp_path, monkeypatch, capsys):
    import geometry

    seen = []

    class Stop(Exception):
        pass

    def fake_mesh(design, settings, cache_dir=None):
        seen.append(design)
        raise Stop

    monkeypatch.setattr(geometry, "mesh_design", fake_mesh)
    monkeypatch.setattr("studies.commands.geometry.mesh_design", fake_mesh)
    path = write_design(SPADesign(theta_deg=60.0, length_mm=160.0), tmp_path / "d.json")
    # the meshing is stopped (an internal error, exit 1) once the design has reached it
    assert cli.main(["geometry", "--design", str(path), "--out", str(tmp_path / "g")]) == 1
    assert cli.main(["fea", "--design", str(path), "--theta", "120", "--chamber-gap-mm",
                     "2.5", "--out", str(tmp_path / "f"), "--mesh-cache", str(tmp_path / "m")]
                    ) == 1
    assert "Stop" in capsys.readouterr().err
    assert seen == [SPADesign(theta_deg=60.0, length_mm=160.0),
                    SPADesign(theta_deg=120.0, length_mm=160.0, chamber_gap_mm=2.5)]


def test_inverse_confirms_with_the_actuator_of_the_curves_or_the_flags(monkeypatch, capsys,
                                                                      tmp_path):
    import numpy as np

    import twin.inverse
    from fea.presets import TPU_85A_NINJAFLEX, TPU_95A

    seen = []

    def fake_confirm(theta_deg, pressure_mpa, *, design=None, material=None, **_):
        seen.append((design, material))
        return np.zeros(3)

    monkeypatch.setattr(twin.inverse, "confirm_tip_mm", fake_confirm)
    argv = ["inverse", "--theta", "60", "--target", "130,0,-20", "--confirm", "--json"]
    assert cli.main(argv) == 0
    assert cli.main([*argv, "--material", "TPU_85A_NINJAFLEX", "--length-mm", "150"]) == 0
    assert cli.main(["design-search", "--target", "130,0,-20", "--json", "--out",
                     str(tmp_path / "ws.png"), "--n-chambers", "12"]) == 0
    answer = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    (d0, m0), (d1, m1), (d2, m2) = seen
    assert d0 == SPADesign(theta_deg=60.0) and m0 == TPU_95A  # the shipped curves' own
    assert d1 == SPADesign(theta_deg=60.0, length_mm=150.0) and m1 == TPU_85A_NINJAFLEX
    assert d2 == SPADesign(theta_deg=answer["theta_deg"], n_chambers=12) and m2 == TPU_95A
