"""Every output all-or-nothing: failed, full, read-only or interrupted writes keep the old files.

The output-set mechanics (studies.atomic) first, then the data-loss cases of issue 14 command by
command, then the unwritable-output catalogue: every command refuses a read-only or full
``--out``/``--cache-dir``/``--json`` (and a wrong suffix) in one line with exit 2, before it
computes anything.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from _data_curves import ArcCurve, arc_curve
from _faults import no_space, snapshot, tmpfs

from studies import atomic
from studies.atomic import (
    OutputNotWritable,
    atomic_write_text,
    check_writable,
    output_set,
    remove_stale_temps,
)
from studies.schema import read_dataset, sidecar_path, write_dataset
from studies.sequences import generate_sequences

TESTS = Path(__file__).parent
ROOT = TESTS.parent
FIT_CSV = ROOT / "fea" / "data" / "sainsmart-tpu-95a.csv"


def _old_files(folder: Path) -> dict[str, bytes]:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "a.txt").write_text("old a")
    (folder / "rep").mkdir()
    (folder / "rep" / "old.md").write_text("old report")
    return snapshot(folder)


def _fea_table(thetas) -> pd.DataFrame:
    seqs = generate_sequences(n_sequences=2, n_steps=16, seed=3)
    return pd.concat([pd.DataFrame({
        "source": "fea", "design_id": "0123456789abcdef", "theta_deg": float(t),
        "sequence_id": seqs["sequence_id"], "step": seqs["step"], "time_s": seqs["time_s"],
        "pressure_mpa": seqs["pressure_mpa"], "x_mm": 95.0, "y_mm": 0.0, "z_mm": -t / 10})
        for t in thetas], ignore_index=True)


@pytest.fixture
def fake_fea(monkeypatch, tmp_path_factory):
    """The CLI's FEA replaced by the closed-form arc; returns the list of solved angles."""
    import fea

    monkeypatch.setattr(fea, "response_curve", arc_curve)
    monkeypatch.setattr(fea.ResponseCurve, "load", ArcCurve.load)
    log = tmp_path_factory.mktemp("solves") / "solves.txt"
    monkeypatch.setenv("SPATWIN_TEST_CALLS", str(log))
    return lambda: [float(v) for v in log.read_text().split()] if log.exists() else []


def _cli(argv, capsys):
    from studies.cli import main

    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


# --- the output set --------------------------------------------------------------------------

def test_a_set_is_committed_whole(tmp_path):
    _old_files(tmp_path)
    with output_set() as outs:
        outs.file(tmp_path / "a.txt").write_text("new a")
        outs.file(tmp_path / "sub" / "b.txt").write_text("new b")
        (outs.folder(tmp_path / "rep") / "new.md").write_text("new report")
    assert snapshot(tmp_path) == {"a.txt": b"new a", "sub/b.txt": b"new b",
                                  "rep/new.md": b"new report"}


@pytest.mark.parametrize("error", [RuntimeError("writer died"), KeyboardInterrupt(),
                                   SystemExit(143), OSError(errno.ENOSPC, "No space")])
def test_an_error_in_the_block_keeps_every_old_file_and_leaves_nothing(tmp_path, error):
    before = _old_files(tmp_path)
    with pytest.raises(type(error)), output_set() as outs:
        outs.file(tmp_path / "a.txt").write_text("half")
        (outs.folder(tmp_path / "rep") / "new.md").write_text("new")
        outs.file(tmp_path / "c.txt").write_text("new c")
        outs.file(tmp_path / "new" / "sub" / "d.txt").write_text("new d")
        raise error
    assert snapshot(tmp_path) == before
    assert not (tmp_path / "new").exists()  # no folder made for the set is left either


@pytest.mark.parametrize("exchange", [True, False], ids=["renameat2", "two-renames"])
def test_a_failure_inside_the_commit_puts_the_old_files_back(tmp_path, monkeypatch, exchange):
    before = _old_files(tmp_path)
    (tmp_path / "z.txt").write_text("old z")
    before = snapshot(tmp_path)
    if not exchange:
        monkeypatch.setattr(atomic, "_exchange", lambda a, b: False)
    real_replace = os.replace

    def replace(src, dst):
        if Path(dst).name == "z.txt":
            raise OSError(errno.EIO, "disk gone")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(OSError, match="disk gone"), output_set() as outs:
        outs.file(tmp_path / "a.txt").write_text("new a")
        (outs.folder(tmp_path / "rep") / "new.md").write_text("new")
        outs.file(tmp_path / "z.txt").write_text("new z")
    assert snapshot(tmp_path) == before


def test_a_staged_path_the_writer_never_created_fails_the_set(tmp_path):
    before = _old_files(tmp_path)
    with pytest.raises(FileNotFoundError, match="did not create"), output_set() as outs:
        outs.file(tmp_path / "a.txt").write_text("new")
        outs.file(tmp_path / "b.txt")
    assert snapshot(tmp_path) == before


_KILLED = textwrap.dedent("""
    import os, signal, sys
    from pathlib import Path
    from studies.atomic import output_set
    folder = Path(sys.argv[1])
    with output_set() as outs:
        outs.file(folder / "a.txt").write_text("half")
        (outs.folder(folder / "rep") / "new.md").write_text("new")
        os.kill(os.getpid(), getattr(signal, sys.argv[2]))
""")


def test_sigterm_rolls_back_like_ctrl_c(tmp_path):
    before = _old_files(tmp_path)
    done = subprocess.run([sys.executable, "-c", _KILLED, str(tmp_path), "SIGTERM"])
    assert done.returncode == 128 + signal.SIGTERM
    assert snapshot(tmp_path) == before


def test_kill_9_keeps_the_old_files_and_the_next_writer_clears_the_temporaries(tmp_path):
    before = _old_files(tmp_path)
    done = subprocess.run([sys.executable, "-c", _KILLED, str(tmp_path), "SIGKILL"])
    assert done.returncode == -signal.SIGKILL
    assert (tmp_path / "a.txt").read_text() == "old a"
    assert (tmp_path / "rep" / "old.md").read_text() == "old report"
    assert len(snapshot(tmp_path)) > len(before)  # the killed writer's temporaries
    atomic_write_text(tmp_path / "other.txt", "x")  # any later write in the folder clears them
    assert snapshot(tmp_path) == {**before, "other.txt": b"x"}


def test_a_folder_swap_a_kill_interrupted_is_undone(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()
    backup = tmp_path / f".rep.{dead}.0badc0de.bak"  # old folder moved aside, new not yet in
    backup.mkdir()
    (backup / "old.md").write_text("old report")
    remove_stale_temps(tmp_path)
    assert snapshot(tmp_path) == {"rep/old.md": b"old report"}


# --- writability before computing -------------------------------------------------------------

def test_check_writable_refuses_suffix_kind_and_a_full_disk(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match=r"--out 'd.txt' must end in .parquet or .csv"):
        check_writable("d.txt", flag="--out", suffixes=(".parquet", ".csv"))
    with pytest.raises(OutputNotWritable, match="is a folder; give a file name"):
        check_writable(tmp_path, flag="--out")
    (tmp_path / "f").write_text("")
    with pytest.raises(OutputNotWritable, match="is a file; give a folder"):
        check_writable(tmp_path / "f", flag="--out", folder=True)
    with pytest.raises(OutputNotWritable, match=r"f is a file, not a folder"):
        check_writable(tmp_path / "f" / "g.csv", flag="--out")
    monkeypatch.setattr(os, "write", no_space)
    with pytest.raises(OSError, match=r"^--json .*No space left on device\); free some space"):
        check_writable(tmp_path / "new" / "fit.json", flag="--json")
    monkeypatch.undo()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f"]  # no probe, no folder made


@pytest.mark.parametrize("read_only", [True, False], ids=["read-only", "full"])
def test_check_writable_on_a_real_small_file_system(tmp_path, read_only):
    with tmpfs(tmp_path / "fs", size_kib=32, read_only=read_only) as fs:
        why = "Read-only file system" if read_only else "No space left on device"
        with pytest.raises(OSError, match=f"--out {fs}/sub/d.csv: cannot write in {fs} "
                                          rf"\({why}\)") as info:
            check_writable(fs / "sub" / "d.csv", flag="--out")
        assert info.value.errno == (errno.EROFS if read_only else errno.ENOSPC)
        assert "\n" not in str(info.value) and list(fs.iterdir()) == []


# --- data loss, case by case ------------------------------------------------------------------

def test_fea_dataset_where_every_angle_fails_keeps_the_existing_dataset(
        tmp_path, fake_fea, monkeypatch, capsys):
    out = tmp_path / "existing.parquet"
    write_dataset(_fea_table([35.0, 90.0]), out, {"run": "old"})
    before = snapshot(tmp_path)
    monkeypatch.setenv("SPATWIN_TEST_FAIL", "90")
    code, stdout, err = _cli(["fea-dataset", "--thetas", "90", "--out", out, "--cache-dir",
                              tmp_path / "cache", "--no-progress"], capsys)
    assert code == 1 and fake_fea() == [90.0]
    assert err.strip().splitlines() == [
        f"spatwin fea-dataset: solver failure: none of the 1 angles finished; {out} was not "
        "written (an existing file is left as it was)"]
    assert "FAILED theta 90 deg" in stdout and "nothing written" in stdout
    assert {k: v for k, v in snapshot(tmp_path).items() if not k.startswith("cache")} == before
    assert read_dataset(out)[1]["run"] == "old"


def test_csv_sidecar_records_rows_and_hash_and_a_mismatched_pair_is_refused(tmp_path):
    path = tmp_path / "d.csv"
    write_dataset(_fea_table([35.0, 60.0, 90.0, 120.0, 145.0]), path, {"angles": 5})
    side = json.loads(sidecar_path(path).read_text())
    assert side["table"]["rows"] == 5 * 16 and len(side["table"]["sha256"]) == 64
    df, meta = read_dataset(path)
    assert len(df) == 80 and "table" not in meta and meta["angles"] == 5
    five_angle_sidecar = sidecar_path(path).read_bytes()
    write_dataset(_fea_table([60.0]), path, {"angles": 1})
    sidecar_path(path).write_bytes(five_angle_sidecar)  # what a half-finished write left
    with pytest.raises(ValueError, match=r"d.csv: the table does not match its sidecar "
                                         r"d.csv.meta.json \(sidecar: 80 rows.*table: 16 rows"):
        read_dataset(path)


@pytest.mark.parametrize("failing", ["table", "sidecar"])
def test_csv_dataset_on_a_full_disk_keeps_the_old_pair(tmp_path, monkeypatch, failing):
    path = tmp_path / "d.csv"
    write_dataset(_fea_table([35.0, 60.0, 90.0, 120.0, 145.0]), path, {"angles": 5})
    before = snapshot(tmp_path)

    def half_then_full(self, *args, **kwargs):
        with open(args[0] if failing == "table" else self, "w") as fh:
            fh.write("half a wri")
        raise OSError(errno.ENOSPC, "No space left on device")

    if failing == "table":
        monkeypatch.setattr(pd.DataFrame, "to_csv", half_then_full)
    else:
        monkeypatch.setattr(Path, "write_text", half_then_full)
    with pytest.raises(OSError, match="No space left"):
        write_dataset(_fea_table([60.0]), path, {"angles": 1})
    monkeypatch.undo()
    assert snapshot(tmp_path) == before
    assert read_dataset(path)[1]["angles"] == 5


def test_csv_dataset_on_a_real_full_file_system_keeps_the_old_pair(tmp_path):
    with tmpfs(tmp_path / "fs", size_kib=160) as fs:
        path = fs / "d.csv"
        write_dataset(_fea_table([60.0]), path, {"angles": 1})
        before = snapshot(fs)
        big = _fea_table(np.linspace(35, 145, 200))  # ~1 MB of CSV
        with pytest.raises(OSError) as info:
            write_dataset(big, path, {"angles": 200})
        assert info.value.errno == errno.ENOSPC
        assert snapshot(fs) == before and read_dataset(path)[1]["angles"] == 1


_STUDY_KILLED = textwrap.dedent("""
    import os, signal, sys
    from pathlib import Path
    import studies.generalisation as g

    def killed_while_writing_the_report(cfg, out, stage):
        (stage / "errors.parquet").write_bytes(b"")        # where the kill came before
        (stage / "models").mkdir()
        (stage / "models" / "ESN-tuned.npz").write_bytes(b"new model")
        os.kill(os.getpid(), getattr(signal, sys.argv[2]))

    g._run = killed_while_writing_the_report
    g.run(g.GeneralisationConfig(out_dir=sys.argv[1]))
""")


@pytest.mark.parametrize("sig", ["SIGKILL", "SIGTERM"])
def test_the_study_killed_while_writing_its_report_leaves_the_old_report(tmp_path, sig):
    report = tmp_path / "report"
    report.mkdir()
    for name, data in (("report.md", b"# old"), ("errors.parquet", b"old errors"),
                       ("rmse_vs_theta.png", b"old png"), ("models/ESN-tuned.npz", b"old")):
        (report / name).parent.mkdir(exist_ok=True)
        (report / name).write_bytes(data)
    before = snapshot(tmp_path)
    done = subprocess.run([sys.executable, "-c", _STUDY_KILLED, str(report), sig])
    assert done.returncode == (-signal.SIGKILL if sig == "SIGKILL" else 128 + signal.SIGTERM)
    after = snapshot(tmp_path)
    assert {k: v for k, v in after.items() if k.startswith("report/")} == before
    assert (after == before) == (sig == "SIGTERM")  # a kill -9 leaves the staged folder ...
    remove_stale_temps(tmp_path)  # ... which the next run clears first
    assert snapshot(tmp_path) == before


def test_the_study_refuses_a_folder_that_is_not_a_report(tmp_path):
    from studies.errors import StudiesError
    from studies.generalisation import check_report_folder

    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(StudiesError, match="holds files but no report.md"):
        check_report_folder(tmp_path, flag="--out")
    check_report_folder(tmp_path / "new", flag="--out")
    assert not (tmp_path / "new").exists()
    from studies.generalisation import GeneralisationConfig, run

    with pytest.raises(StudiesError, match="cache_dir .* is inside out_dir"):
        run(GeneralisationConfig(out_dir=str(tmp_path / "new"),
                                 cache_dir=str(tmp_path / "new" / "cache")))
    assert not (tmp_path / "new").exists()


def test_geometry_on_a_full_disk_writes_none_of_its_files(tmp_path, monkeypatch, capsys):
    import geometry.export

    old = {f"spa.{k}": b"old" for k in ("stl", "vtu", "msh", "png")}
    for name, data in old.items():
        (tmp_path / name).write_bytes(data)
    monkeypatch.setattr(geometry.export, "plot_design", no_space)  # the last of the four
    code, _, err = _cli(["geometry", "--out", tmp_path / "spa", "--mesh-size", "8", "--order",
                         "1"], capsys)
    assert code == 2 and err.count("\n") == 1 and "No space left on device" in err
    assert snapshot(tmp_path) == old


def test_geometry_on_a_real_small_file_system_writes_none_of_its_files(tmp_path, capsys):
    # 256 KiB: room for the STL (~100 KB) and the VTU (~70 KB) of this mesh, not the MSH
    with tmpfs(tmp_path / "fs", size_kib=256) as fs:
        code, _, err = _cli(["geometry", "--out", fs / "spa", "--mesh-size", "8", "--order",
                             "1"], capsys)
        assert code == 2 and err.count("\n") == 1
        assert f"{fs}/spa.msh: could not be written (" in err  # the STL and the VTU fitted
        assert "nothing was changed; free some space" in err
        assert list(fs.iterdir()) == []


def test_fit_material_on_a_full_disk_leaves_no_temporary(tmp_path, monkeypatch, capsys):
    import fea.fit

    (tmp_path / "fit.json").write_text("{}")
    monkeypatch.setattr(fea.fit, "plot_fit", no_space)
    code, _, err = _cli(["fit-material", FIT_CSV, "--json", tmp_path / "fit.json", "--plot",
                         tmp_path / "fit.png"], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert snapshot(tmp_path) == {"fit.json": b"{}"}


def test_bench_writes_dataset_curves_and_plot_together_or_not_at_all(
        tmp_path, fake_fea, monkeypatch, capsys):
    import studies.plots_data

    out = tmp_path / "out"
    argv = ["bench", "--cache-dir", tmp_path / "cache", "--no-progress", "--out",
            out / "b.csv", "--plot", "--n-sequences", "8", "--n-steps", "120", "--n-test", "4",
            "--n-test-steps", "-1"]
    plot_bench = studies.plots_data.plot_bench
    monkeypatch.setattr(studies.plots_data, "plot_bench", no_space)  # the last of the set
    code, _, err = _cli(argv, capsys)
    assert code == 2 and err.count("\n") == 1 and "nothing was changed" in err
    assert not out.exists()
    monkeypatch.setattr(studies.plots_data, "plot_bench", plot_bench)
    code, _, err = _cli(argv, capsys)
    assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["b.csv", "b.csv.meta.json", "b.png",
                                                     "b_curves.parquet"]


def test_a_curve_the_full_cache_cannot_take_is_kept(tmp_path, fake_fea, monkeypatch, capsys):
    monkeypatch.setattr(ArcCurve, "save", no_space)
    out = tmp_path / "d.parquet"
    code, stdout, err = _cli(["fea-dataset", "--thetas", "60,120", "--out", out,
                              "--cache-dir", tmp_path / "cache", "--no-progress"], capsys)
    assert code == 0 and sorted(fake_fea()) == [60.0, 120.0]
    assert "2/2 angles done (2 computed" in stdout and stdout.count("not cached: theta") == 2
    df, meta = read_dataset(out)
    assert sorted(df["theta_deg"].unique()) == [60.0, 120.0]
    assert [f["theta_deg"] for f in meta["cache_failures"]] == [60.0, 120.0]
    assert meta["angles"]["60"]["cache_file"] is None
    assert list((tmp_path / "cache").iterdir()) == []


# --- the unwritable-output catalogue ----------------------------------------------------------

def _catalogue(bad: Path, ok: Path, any_file: Path) -> list[tuple[str, list]]:
    """(flag, argv) per command and output flag, the output pointing at ``bad``."""
    return [
        ("--out", ["sequences", "--out", bad / "s.csv"]),
        ("--out", ["fea-dataset", "--thetas", "90", "--out", bad / "d.parquet"]),
        ("--cache-dir", ["fea-dataset", "--thetas", "90", "--out", ok / "d.parquet",
                         "--cache-dir", bad / "cache"]),
        ("--out", ["fea", "--out", bad / "fea"]),
        ("--out", ["geometry", "--out", bad / "spa"]),
        ("--cache-dir", ["geometry", "--out", ok / "spa", "--cache-dir", bad / "meshes"]),
        ("--json", ["fit-material", FIT_CSV, "--json", bad / "fit.json"]),
        ("--plot", ["fit-material", FIT_CSV, "--plot", bad / "fit.png"]),
        ("--out", ["bench", "--out", bad / "bench.parquet"]),
        ("--cache-dir", ["bench", "--out", ok / "bench.parquet", "--cache-dir", bad / "c"]),
        ("--out", ["import", any_file, "--theta", "60", "--out", bad / "run.parquet"]),
        ("--out", ["study", "generalisation", "--out", bad / "report"]),
        ("--cache-dir", ["study", "generalisation", "--out", ok / "report", "--cache-dir",
                         bad / "c"]),
        ("--out", ["compare", "--theta", "90", "--model", any_file, "--out", bad / "c.png"]),
        ("--out", ["tune", "--data", any_file, "--out", bad / "m.npz"]),
        ("--storage", ["tune", "--data", any_file, "--storage", f"sqlite:///{bad}/t.db"]),
        ("--out", ["twin", "--theta", "90", "--model", any_file, "--replay", any_file,
                   "--table", any_file, "--out", bad / "twin"]),
        ("--table", ["twin", "--make-table", "--curves", any_file, "--table",
                     bad / "table.npz"]),
        ("--out", ["design-search", "--target", "90,0,-20", "--out", bad / "w.png"]),
        ("--out", ["track", "--theta", "90", "--target", any_file, "--out", bad / "t.csv"]),
        ("--out", ["predict", "--model", any_file, "--data", any_file, "--out",
                   bad / "p.csv"]),
    ]


_CASES = [f"{argv[0]} {flag}" for flag, argv in _catalogue(Path(), Path(), Path())]


@pytest.mark.parametrize("read_only", [True, False], ids=["read-only", "full"])
@pytest.mark.parametrize("case", range(len(_CASES)), ids=_CASES)
def test_an_unwritable_output_is_one_line_and_exit_2_before_any_work(
        tmp_path, capsys, fake_fea, case, read_only):
    any_file = tmp_path / "input.csv"
    any_file.write_text("x\n")
    with tmpfs(tmp_path / "fs", size_kib=32, read_only=read_only) as fs:
        flag, argv = _catalogue(fs, tmp_path / "ok", any_file)[case]
        code, stdout, err = _cli(argv, capsys)
        reason = "Read-only file system" if read_only else "No space left on device"
        assert code == 2, (stdout, err)
        assert err.count("\n") == 1 and err.startswith(f"spatwin {argv[0]}: error: {flag} ")
        assert reason in err
        assert list(fs.iterdir()) == []
    assert fake_fea() == []  # nothing was solved
    assert not (tmp_path / "ok").exists()


@pytest.mark.parametrize("argv", [
    ["fea-dataset", "--thetas", "90", "--out", "d.txt"],
    ["sequences", "--out", "s.xlsx"],
    ["bench", "--out", "b.txt"],
    ["import", "x.csv", "--theta", "60", "--out", "run.json"],
    ["tune", "--data", "x.csv", "--out", "m.json"],
    ["fit-material", "x.csv", "--json", "fit.txt"],
], ids=lambda argv: argv[0])
def test_a_wrong_output_suffix_is_refused_before_any_work(tmp_path, capsys, fake_fea,
                                                           monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "x.csv").write_text("x\n")
    code, _, err = _cli(argv, capsys)
    assert code == 2 and err.count("\n") == 1 and "must end in ." in err
    assert fake_fea() == [] and sorted(p.name for p in tmp_path.iterdir()) == ["x.csv"]
