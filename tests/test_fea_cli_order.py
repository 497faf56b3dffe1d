"""``spatwin fea --order 1`` meshes with linear tetrahedra, as it solves (it meshed quadratic)."""

from fea.curve import ResponseCurve
from studies import cli


def test_order_reaches_the_mesh(tmp_path):
    code = cli.main(["fea", "--order", "1", "--mesh-size", "10", "--wall-size", "10",
                     "--pmax", "0.1", "--steps", "1", "--no-vtu", "--out", str(tmp_path / "o"),
                     "--mesh-cache", str(tmp_path / "m")])
    assert code == 0
    meta = ResponseCurve.load(tmp_path / "o" / "tip_curve.parquet").meta
    assert meta["mesh"]["order"] == 1
    assert meta["solver"]["order"] == 1 and meta["solver"]["mixed"] is False
