"""`spatwin fea`: --order reaches the mesh (it meshed quadratic); --pmax and --material default
to the design preset's."""

from fea.curve import ResponseCurve
from fea.presets import DESIGN_P_MAX_MPA
from studies import cli


def test_order_reaches_the_mesh(tmp_path):
    code = cli.main(["fea", "--order", "1", "--mesh-size", "10", "--wall-size", "10",
                     "--pmax", "0.1", "--steps", "1", "--no-vtu", "--out", str(tmp_path / "o"),
                     "--mesh-cache", str(tmp_path / "m")])
    assert code == 0
    meta = ResponseCurve.load(tmp_path / "o" / "tip_curve.parquet").meta
    assert meta["mesh"]["order"] == 1
    assert meta["solver"]["order"] == 1 and meta["solver"]["mixed"] is False


def test_pmax_defaults_to_the_design_presets():
    import argparse

    from studies.commands import fea as fea_cmd

    parser = argparse.ArgumentParser()
    fea_cmd.add_arguments(parser)

    def pmax(*argv):
        return fea_cmd.p_max_mpa(parser.parse_args(["--out", "o", *argv]))

    assert pmax() == 0.6
    assert pmax("--design", "large-bending") == DESIGN_P_MAX_MPA["large-bending"]
    assert pmax("--design", "my-spa.json") == 0.6
    assert pmax("--design", "large-bending", "--pmax", "0.5") == 0.5


def test_material_defaults_to_the_design_presets():
    import argparse

    from studies.commands import fea as fea_cmd

    parser = argparse.ArgumentParser()
    fea_cmd.add_arguments(parser)

    def material(*argv):
        return fea_cmd.material_spec(parser.parse_args(["--out", "o", *argv]))

    assert material() == "TPU_95A"
    assert material("--design", "large-bending") == "TPU_85A_NINJAFLEX"
    assert material("--design", "my-spa.json") == "TPU_95A"
    assert material("--design", "large-bending", "--material", "TPU_95A") == "TPU_95A"
