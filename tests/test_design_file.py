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
    with pytest.raises(DesignError, match=r"--design 'large_bend': neither a design file nor "
                                          r"a preset of geometry.presets \(default, "):
        design_from_args(_parse(["--design", "large_bend"]))
    with pytest.raises(FileNotFoundError):
        design_from_args(_parse(["--design", tmp_path / "missing.json"]))
