"""The live-FEA simulator: answers never block the caller and equal a direct solve."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from twin import LiveFEASimulator


def test_answers_are_the_newest_finished_solve_and_never_block() -> None:
    gate = threading.Event()
    calls: list[float] = []

    def solve(p: float) -> np.ndarray:
        calls.append(p)
        gate.wait()
        return np.array([p, 2 * p, 3 * p])

    with LiveFEASimulator(solve, theta_deg=60.0, executor="thread") as live:
        # the worker is held inside the first solve: every request still returns at once
        readings = [live.request(k, 0.1 * (k + 1), 60.0) for k in range(5)]
        assert all(not r.available for r in readings)
        gate.set()
        assert live.wait(timeout_s=30.0)
        assert calls == [0.1, 0.5]  # the running one, then only the newest waiting command
        assert (live.n_solved, live.n_dropped) == (2, 3)
        r = live.request(5, 0.5, 60.0)  # a pressure already solved: answered at once
        assert (r.step, r.lag_steps) == (5, 0)
        np.testing.assert_allclose(r.tip_mm, [0.5, 1.0, 1.5])
        with pytest.raises(ValueError, match="theta_deg must be 60"):
            live.request(6, 0.2, 61.0)
        live.reset()
        assert not live.request(0, 0.2, 60.0).available  # answers forgotten


def test_a_failing_solve_is_counted_and_the_twin_goes_on() -> None:
    def solve(p: float) -> np.ndarray:
        if p > 0.5:
            raise RuntimeError("did not converge")
        return np.full(3, p)

    with LiveFEASimulator(solve, executor="thread") as live:
        live.request(0, 0.6, 90.0)
        assert live.wait(timeout_s=30.0)
        live.request(1, 0.2, 90.0)
        assert live.wait(timeout_s=30.0)
        r = live.request(2, 0.2, 90.0)
        assert live.n_failed == 1 and r.step == 2
        np.testing.assert_allclose(r.tip_mm, 0.2)


@pytest.mark.slow
def test_worker_process_equals_a_direct_solve(tmp_path) -> None:
    """A spawned worker meshing and solving a coarse P1 SPA gives the direct solve's tip."""
    from fea.presets import TPU_95A
    from fea.settings import SolverSettings
    from geometry import MeshSettings, SPADesign
    from twin.live import fea_tip_mm

    design = SPADesign(theta_deg=60.0)
    mesh, solver = MeshSettings(size_mm=6.0, order=1), SolverSettings(order=1, mixed=False)
    direct = fea_tip_mm(0.2, design=design, material=TPU_95A, mesh_settings=mesh,
                        solver_settings=solver, cache_dir=str(tmp_path))
    with LiveFEASimulator.for_design(design, TPU_95A, mesh_settings=mesh,
                                     solver_settings=solver, cache_dir=tmp_path) as live:
        assert not live.request(0, 0.2, 60.0).available
        assert live.wait(timeout_s=1800.0)
        r = live.request(1, 0.2, 60.0)
    assert live.n_failed == 0 and r.step == 1
    np.testing.assert_allclose(r.tip_mm, direct, rtol=0, atol=1e-9)
