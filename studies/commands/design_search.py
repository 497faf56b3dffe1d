"""``spatwin design-search``: the angle and pressure that put the tip nearest a target point.

Searches the FEA response surface tip(theta, p) (the shipped default-mesh curves of 23 angles,
interpolated in angle and pressure) over theta in 35..145 deg and the pressure range, confirms
the chosen design with one fresh FEA solve (skip with ``--no-confirm``) and draws the reachable
workspace over theta and p with the target and the answer (PNG).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from studies.commands.inverse import (
    add_common,
    confirm_into,
    load_table,
    parse_range,
    parse_triple,
    report,
)

NAME = "design-search"
HELP = "angle and pressure that reach a target X,Y,Z, FEA-confirmed, with a workspace PNG"

_PLOT_THETAS_DEG = np.arange(35.0, 145.1, 5.0)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_common(parser)
    parser.add_argument("--theta-range", default="35:145",
                        help="angles searched LO:HI, deg (within 35:145)")
    parser.add_argument("--no-confirm", action="store_true",
                        help="skip the confirming FEA solve (~30 s)")
    parser.add_argument("--out", type=Path, default=Path("out/design-search.png"),
                        help="workspace PNG (default out/design-search.png)")


def plot_workspace(table, answer: dict, path: Path, pressure_range_mpa) -> Path:
    """The tip workspace over theta and p (x-z and y-z views), target and answer (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from studies.atomic import atomic_path
    from twin.inverse import workspace

    pressures = np.linspace(*pressure_range_mpa, 51)
    tips = workspace(table, _PLOT_THETAS_DEG, pressures)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), constrained_layout=True)
    cmap = plt.get_cmap("viridis")
    norm = matplotlib.colors.Normalize(_PLOT_THETAS_DEG[0], _PLOT_THETAS_DEG[-1])
    for ax, (a, b) in zip(axes, ((1, 2), (0, 2)), strict=True):
        for k, theta in enumerate(_PLOT_THETAS_DEG):
            ax.plot(tips[k, :, a], tips[k, :, b], color=cmap(norm(theta)), lw=1)
        for i in range(0, pressures.size, 10):
            ax.plot(tips[:, i, a], tips[:, i, b], color="0.6", lw=0.6, ls=":")
        ax.plot(*(answer["target_mm"][c] for c in (a, b)), "r*", ms=12, label="target")
        ax.plot(*(answer["tip_mm"][c] for c in (a, b)), "ko", mfc="none", ms=9,
                label=f"answer ({answer['theta_deg']:.1f} deg, {answer['pressure_mpa']:.3f} MPa)")
        if "confirmed_tip_mm" in answer:
            ax.plot(*(answer["confirmed_tip_mm"][c] for c in (a, b)), "k+", ms=10,
                    label="FEA confirmation")
        ax.set_xlabel("xyz"[a] + " (mm)")
        ax.set_ylabel("xyz"[b] + " (mm)")
    axes[0].set_aspect("equal", adjustable="datalim")  # y-z: the bending plane, true shape
    axes[0].legend(loc="best", fontsize=8)
    fig.colorbar(matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap), ax=axes,
                 label="theta (deg); dotted: iso-pressure every "
                       f"{10 * (pressures[1] - pressures[0]):.2f} MPa")
    fig.suptitle("Reachable tip workspace (FEA curves, interpolated in theta and p)")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def run(args: argparse.Namespace) -> int:
    from studies.atomic import check_writable
    from twin.inverse import REACH_TOL_MM, design_search

    check_writable(args.out, flag="--out", suffixes=(".png",))
    target = parse_triple(args.target)
    prange = parse_range(args.pressure_range)
    trange = parse_range(args.theta_range, "--theta-range")
    tol = REACH_TOL_MM if args.tolerance is None else args.tolerance
    table = load_table(args.curves)
    answer = design_search(table, target, pressure_range_mpa=prange, theta_range_deg=trange,
                           tolerance_mm=tol).to_dict()
    if not args.no_confirm:
        confirm_into(answer, args)
    answer["workspace_png"] = str(plot_workspace(table, answer, args.out, prange))
    print(json.dumps(answer) if args.json else
          report(answer, "design search") + f"\nworkspace: {answer['workspace_png']}")
    return 0
