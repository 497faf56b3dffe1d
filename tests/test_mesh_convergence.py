"""Mesh-series analysis (`fea.convergence`) and `spatwin mesh-convergence`."""

import json

import numpy as np
import pandas as pd
import pytest

from fea.convergence import DRIFT_ALIGNMENT, mesh_series
from studies import cli


def _power_series(h, limit, coef, p):
    """Travel t_i = limit + coef h_i^p at each level: (m, L, 3)."""
    return np.stack([limit + coef * hi**p for hi in h])


def test_a_power_law_series_gives_its_order_limit_and_errors():
    h = np.array([4.0, 2.83, 2.0])  # the sqrt(2) steps of a wall series
    limit = np.array([[-10.0, 5.0, -60.0], [-20.0, 8.0, -95.0]])  # two levels
    coef = np.array([[0.2, -0.1, 0.5], [0.4, -0.3, 1.1]])
    rep = mesh_series(h[::-1], _power_series(h, limit, coef, 1.5)[::-1])  # any order in
    np.testing.assert_allclose(rep.size_mm, h)  # coarse to fine out
    np.testing.assert_allclose(rep.order, 1.5, rtol=1e-8)
    assert rep.asymptotic and not rep.drifting
    want = np.linalg.norm(coef[None] * h[:, None, None] ** 1.5, axis=2) / np.linalg.norm(
        limit, axis=1)
    np.testing.assert_allclose(rep.error, want, rtol=1e-8)
    assert want.max(axis=1) == pytest.approx([0.099, 0.059, 0.035], abs=1e-3)
    assert rep.converged_mesh(0.05) == 2 and rep.converged_mesh(0.02) is None


def test_changes_that_keep_their_direction_without_shrinking_drift():
    """The theta = 35 large-bending wall series (benchmarks/RESULTS.md, three levels of it):
    the changes keep their direction but hardly shrink, so nothing is claimed."""
    travel = np.array([  # 0.1, 0.5 and 0.7 MPa
        [[-0.466, -16.777, -2.787], [-3.721, -26.294, -67.203], [-12.828, 11.407, -96.981]],
        [[-0.453, -16.764, -2.787], [-3.537, -26.748, -66.677], [-12.072, 10.322, -96.032]],
        [[-0.489, -16.947, -2.677], [-3.463, -27.577, -66.021], [-11.587, 9.803, -94.993]]])
    rep = mesh_series([4, 2.83, 2], travel)
    assert rep.state.tolist() == ["scatter", "drifting", "asymptotic"]
    assert rep.drifting and rep.error is None and rep.converged_mesh(0.05) is None
    assert rep.order[2] == pytest.approx(0.75, abs=0.01)  # p_max alone would fit, at 0.75
    text = rep.verdict(["4", "4:2.83", "4:2"], [0.1, 0.5, 0.7], 0.02)
    assert "DRIFTING at 1 of 3 levels (0.5 MPa)" in text


def test_changes_that_turn_are_scatter_judged_by_spread():
    """The default design's wall series at theta = 90 (4, 3, 2, 1.41 mm walls, 0.6 MPa,
    benchmarks/RESULTS.md): the last change reverses the one before; the spread decides."""
    travel = np.array([[[2.6148, -0.0563, -25.2941]], [[2.6063, -0.0656, -25.5697]],
                       [[2.6270, -0.0296, -25.6469]], [[2.6676, 0.0026, -25.5289]]])
    rep = mesh_series([4.0, 3.0, 2.0, 1.41], travel)
    assert rep.alignment[0] < DRIFT_ALIGNMENT and rep.state.tolist() == ["scatter"]
    np.testing.assert_allclose(rep.spread[:, 0], [0.0137, 0.0039, 0.0050, np.nan], atol=1e-4)
    assert rep.converged_mesh(0.02) == 0 and rep.converged_mesh(0.005) == 1
    assert "4 is within 1.37% of every finer mesh" in rep.verdict(
        ["4", "3", "2", "1.41"], [0.6], 0.02)


def test_two_meshes_give_the_change_only():
    travel = np.array([[[0.0, 0.0, -10.0]], [[0.0, 0.0, -10.1]]])
    rep = mesh_series([4.0, 2.0], travel)
    assert rep.state is None and rep.error is None and rep.converged_mesh(0.5) is None
    assert rep.change[0, 0] == pytest.approx(0.1 / 10.1)
    assert "a third mesh is needed to judge" in rep.verdict(["4", "2"], [0.6], 0.02)
    json.dumps(rep.to_dict())


@pytest.mark.parametrize("sizes, shape", [([4.0], (1, 1, 3)), ([4.0, 4.0], (2, 1, 3)),
                                          ([4.0, -2.0], (2, 1, 3)), ([4.0, 2.0], (2, 1, 2))])
def test_bad_series_are_refused(sizes, shape):
    with pytest.raises(ValueError):
        mesh_series(sizes, np.ones(shape))


def test_cli_writes_the_study_and_resumes_from_the_cache(tmp_path, capsys):
    argv = ["mesh-convergence", "--meshes", "8,12,10", "--order", "1", "--pmax", "0.1",
            "--steps", "2", "--no-progress", "--out", str(tmp_path / "o"),
            "--cache-dir", str(tmp_path / "c")]
    assert cli.main(argv) == 0
    first = capsys.readouterr().out
    record = json.loads((tmp_path / "o" / "convergence.json").read_text())
    assert [m["label"] for m in record["meshes"]] == ["12", "10", "8"]  # coarse to fine
    assert record["convergence"]["size_mm"] == [12.0, 10.0, 8.0]
    assert record["design_hash"] and record["material_hash"] and record["versions"]["sfepy"]
    assert record["verdict"] in first
    frame = pd.read_csv(tmp_path / "o" / "convergence.csv")
    assert len(frame) == 3 * 2 and frame["change_from_previous"].isna().sum() == 2
    assert (tmp_path / "o" / "convergence.png").stat().st_size > 0
    assert cli.main(argv) == 0  # every curve from the cache: the same numbers
    assert json.loads((tmp_path / "o" / "convergence.json").read_text())["convergence"] == \
        record["convergence"]


@pytest.mark.parametrize("meshes, needle", [("4", "at least two meshes"),
                                            ("4,4:4", "same element size"),
                                            ("4,x", "SIZE[:WALL[:EDGE]]"),
                                            ("4,2:0", "SIZE[:WALL[:EDGE]]"),
                                            ("4,4:2:1:1", "SIZE[:WALL[:EDGE]]")])
def test_cli_refuses_a_bad_series_in_one_line(tmp_path, capsys, meshes, needle):
    assert cli.main(["mesh-convergence", "--meshes", meshes, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and "\n" not in err
    assert not (tmp_path / "o").exists()


def test_cli_takes_a_cad_body(tmp_path, capsys):
    """A STEP body (tests/_cad_bodies.py's closed cylinder) through the same series path."""
    from _cad_bodies import cylinder, write_step

    from geometry.cad_import import CADBody

    step = tmp_path / "cyl.step"
    write_step(step, cylinder)
    out = tmp_path / "o"
    assert cli.main(["mesh-convergence", "--cad", str(step), "--meshes", "12,9", "--order", "1",
                     "--pmax", "0.1", "--steps", "1", "--no-progress", "--out", str(out),
                     "--cache-dir", str(tmp_path / "c")]) == 0
    record = json.loads((out / "convergence.json").read_text())
    assert record["design_hash"] == CADBody.from_file(step).content_hash()
    assert "a third mesh is needed to judge" in record["verdict"]
    msh = tmp_path / "cyl.msh"
    msh.write_text("")
    assert cli.main(["mesh-convergence", "--cad", str(msh), "--meshes", "12,9",
                     "--out", str(tmp_path / "m")]) == 2
    assert "keeps its own elements" in capsys.readouterr().err


def test_the_default_series_refines_the_walls():
    import argparse

    from studies.commands import mesh_convergence

    parser = argparse.ArgumentParser()
    mesh_convergence.add_arguments(parser)
    assert parser.parse_args(["--out", "o"]).meshes == [(4.0, None, None), (4.0, 2.83, None),
                                                        (4.0, 2.0, None)]


def test_cli_refuses_factors_larger_than_the_free_memory_in_one_line(tmp_path, capsys,
                                                                      monkeypatch):
    import fea.linsolvers

    monkeypatch.setattr(fea.linsolvers, "_available_kb", lambda: 1)
    argv = ["mesh-convergence", "--meshes", "12,10", "--order", "1", "--pmax", "0.1",
            "--steps", "1", "--no-progress", "--out", str(tmp_path / "o"),
            "--cache-dir", str(tmp_path / "c")]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "mesh 12: the tangent's factors need" in err and "GB of memory is available" in err
    assert not (tmp_path / "o").exists()
