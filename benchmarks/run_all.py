"""Run the benchmarks one after the other and say how long each took (``make bench``).

    .venv/bin/python benchmarks/run_all.py            # the full set: about 1 h on 2 cores
    .venv/bin/python benchmarks/run_all.py --quick    # reduced sizes: a few minutes
    .venv/bin/python benchmarks/run_all.py --only esn,twin

Each benchmark runs in its own process with the arguments below. Its report (stdout) goes to
``out/bench/<name>.md`` and its log to ``out/bench/<name>.log``; files a benchmark would write
(JSON records) go to ``out/bench/`` too, so a run never overwrites the results recorded in
``benchmarks/RESULTS.md`` and beside it. The quick set cuts sizes and repeats (listed per
benchmark in the summary); its numbers show that the benchmarks run, not what RESULTS records.
A benchmark that is missing its reference data (e.g. ``../shared/ref``) reports that and skips.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
OUT = HERE.parent / "out" / "bench"


@dataclass(frozen=True)
class Bench:
    """One benchmark script with its full and quick arguments."""

    name: str
    full: tuple[str, ...]
    quick: tuple[str, ...] | None  # None: not in the quick set (needs long FEA solves)


BENCHES = (
    Bench("mesh", ("--repeat", "2"), ("--repeat", "1")),
    Bench("mr5_term", ("--repeat", "5"), ("--cells", "4", "4", "4", "--repeat", "2")),
    Bench("esn", (), ("--quick", "--repeats", "1", "--step-steps", "2000")),
    Bench("twin", ("--fea",),
          ("--steps", "2000", "--memory-steps", "3000", "--adapt-steps", "1000")),
    Bench("lstm", (), ("--paper-epochs", "1", "--batched-epochs", "20")),
    Bench("tangent", ("--repeat", "3"), None),
    Bench("fea", ("--curves", "35,90,145", "--out", str(OUT / "fea_runs.jsonl")), None),
    Bench("blocked", ("--wall-sizes", "4,3", "--holds", "xyz,z"), None),
    Bench("gravity", (), ()),
    Bench("sweep", ("--thetas", "35:145:5", "--workers", "2", "1",
                    "--out", str(OUT / "sweep_results.json")),
          ("--thetas", "60,120", "--workers", "1", "--order", "1", "--mesh-size", "8",
           "--out", str(OUT / "sweep_results.json"))),
    Bench("cad_roundtrip", ("--sizes", "6,4"), ("--sizes", "6")),
    Bench("calibration", ("--variants", "--parts"), ("--profiles", "default")),
    Bench("hybrid", (), None),  # trains ESNs at 3 sizes x 2 priors: ~10 min even reduced
    Bench("uncertainty", (), None),
    Bench("inverse", (), ("--n-static", "3", "--n-design", "2", "--n-track", "2")),
    Bench("alarms", (), ("--thetas", "60,120", "--seeds", "1")),
    Bench("stiffening", (), ("--thetas", "90", "--seeds", "1")),
    Bench("stream", ("--minutes", "10"), ("--minutes", "0.2")),
    Bench("softarm", (), ("--quick",)),
)


def run(bench: Bench, quick: bool) -> tuple[str, float]:
    """Run one benchmark; returns its status word and wall time in seconds."""
    args = bench.quick if quick else bench.full
    if args is None:
        return "not in --quick", 0.0
    script = HERE / f"bench_{bench.name}.py"
    if not script.exists():
        return "missing", 0.0
    OUT.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with open(OUT / f"{bench.name}.md", "w") as out, open(OUT / f"{bench.name}.log", "w") as log:
        code = subprocess.call([sys.executable, str(script), *args], stdout=out, stderr=log)
    return ("ok" if code == 0 else f"exit {code}"), time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="reduced sizes (a few minutes)")
    parser.add_argument("--only", default="", help="comma list of names, e.g. esn,twin")
    args = parser.parse_args(argv)
    names = [b.name for b in BENCHES]
    chosen = [n for n in args.only.split(",") if n] or names
    unknown = sorted(set(chosen) - set(names))
    if unknown:
        parser.error(f"--only: unknown {', '.join(unknown)}; known: {', '.join(names)}")
    mode = "quick" if args.quick else "full"
    print(f"| benchmark | arguments ({mode}) | status | wall time (s) |")
    print("|---|---|---|---|")
    failed = 0
    for bench in BENCHES:
        if bench.name not in chosen:
            continue
        status, wall = run(bench, args.quick)
        failed += status.startswith("exit")
        shown = bench.quick if args.quick else bench.full
        print(f"| {bench.name} | `{' '.join(shown or ())}` | {status} | {wall:.1f} |", flush=True)
    print(f"\nreports: {OUT}/<name>.md, logs: {OUT}/<name>.log")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
