"""Model rankings of a leave-one-angle-out study: on the recordings vs on the FEA.

Reads the report folders of ``spatwin study run studies/configs/loao.toml`` and, optionally, of
a printed-split run (``spatwin study generalisation --quick``), and prints per axis the mean
over the held-out angles of each model's RMSE on the held-out recordings, on the FEA and on the
bench truth there, each source's model ranking, and the printed split's FEA-scored ranking
(pooled over its 23 angles) for the models both runs have. Rank agreement is Kendall's tau.

    .venv/bin/python benchmarks/study_rankings.py LOAO_DIR [PRINTED_SPLIT_DIR]
"""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd
from scipy.stats import kendalltau


def main(loao: Path, split: Path | None) -> None:
    s = pd.read_csv(loao / "scores.csv")
    mean = s.groupby(["axis", "source", "model"], sort=False)["rmse_mm"].mean().unstack("source")
    ref = None
    if split is not None:
        p = pd.read_csv(split / "scores.csv")
        ref = p[p["source"] == "fea"].set_index(["axis", "model"])["rmse_mm"]
    for axis, t in mean.groupby(level="axis", sort=False):
        t = t.droplevel("axis")
        if ref is not None:
            t["printed-split fea"] = ref.loc[axis].reindex(t.index)
        ranks = t.rank()
        print(f"\n{axis}: mean RMSE (mm) over the 4 held-out angles, rank in brackets")
        print(t.round(3).astype(str).add(" (").add(ranks.astype("Int64").astype(str)).add(")")
              .to_string())
        for other in [c for c in t.columns if c != "experiment"]:
            both = t[["experiment", other]].dropna()
            tau = kendalltau(both["experiment"], both[other]).statistic
            print(f"  Kendall tau, recordings vs {other} ({len(both)} models): {tau:+.2f}")


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]) if len(sys.argv) > 2 else None)
