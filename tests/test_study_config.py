"""Study configuration files: the shipped ones, and one-line errors for every wrong input."""

from __future__ import annotations

import argparse
import subprocess
import sys
import textwrap

import pytest

from studies.errors import ConfigError
from studies.study_config import config_path, load_config, parse_config
from studies.surrogates import SurrogateConfig

GOOD = {
    "angles": {"score": "35:145:55"},
    "protocol": {"kind": "leave-one-angle-out"},
    "models": [{"name": "ESN", "kind": "esn", "params": {"sizes": [50], "n_folds": 2}}],
}


def with_(section: str, key: str, value):
    data = {k: (dict(v) if isinstance(v, dict) else list(v)) for k, v in GOOD.items()}
    data.setdefault(section, {})[key] = value
    return data


def test_the_shipped_configurations_load():
    for name in ("paper", "quick", "hard", "loao", "nprinted"):
        cfg = load_config(config_path(name))
        assert cfg.thetas_deg[0] == 35.0 and len(cfg.thetas_deg) == 23
        assert cfg.description
    assert load_config(config_path("loao")).protocol == "leave-one-angle-out"
    assert load_config(config_path("nprinted")).n_printed == (2, 3, 4)
    loao = [e.kind for e in load_config(config_path("loao")).model_entries]
    assert loao == ["esn", "esn-tuned", "arx", "windowed-linear", "lstm"]


def test_quick_toml_is_the_quick_study_as_it_was_coded():
    """Before the configuration files, quick mode was this SurrogateConfig with workers=2;
    issue 17's rows (the ARX anchor, the source study's Table 1 ESN, the hybrid) come after
    today's models, so their scores keep their order."""
    before = SurrogateConfig(esn_sizes=(100, 300), n_folds=3, tune_trials=8, tune_rounds=2,
                             lstm_hidden=64, lstm_epochs=30)
    cfg = load_config(config_path("quick"))
    n = len(before.entries())
    assert cfg.model_entries[:n] == before.entries()
    assert [e.kind for e in cfg.model_entries[n:]] == ["arx", "esn-table1", "hybrid", "hybrid"]
    assert cfg.seed_list == (42,) and cfg.workers == 2 and cfg.protocol == "printed-split"
    paper = load_config(config_path("paper"))
    assert paper.model_entries[:n] == SurrogateConfig().entries()
    assert [e.kind for e in paper.model_entries[n:]] == ["arx", "esn-table1", "hybrid", "hybrid"]
    assert paper.model_entries[-1].ensemble.members == 16


def test_the_shipped_configurations_say_their_mode_and_profile():
    modes = {name: load_config(config_path(name)).mode
             for name in ("paper", "quick", "hard", "loao", "nprinted")}
    assert modes == {"paper": "full", "quick": "quick", "hard": "quick", "loao": "quick",
                     "nprinted": "quick"}
    hard, quick = load_config(config_path("hard")), load_config(config_path("quick"))
    assert hard.bench_profile == "hard" and quick.bench_profile == "default"
    assert hard.model_entries == quick.model_entries  # quick-sized, on the other bench
    assert quick.description.startswith("What quick mode cuts")


@pytest.mark.parametrize(("data", "match"), [
    (with_("study", "mode", "fast"), r"\[study\] mode must be one of quick, full, got 'fast'"),
    (with_("data", "bench_profile", "harder"),
     r"\[data\] bench_profile must be one of default, hard, got 'harder'"),
    ({**with_("data", "bench_profile", "hard"), "data": {"bench_profile": "hard",
                                                        "path": "mine.parquet"}},
     r"bench_profile 'hard' picks a shipped bench dataset, but a data path"),
])
def test_a_wrong_mode_or_profile_names_the_key(data, match):
    with pytest.raises(ConfigError, match=match):
        parse_config(data, "s.toml")


def test_a_good_config_reads():
    cfg = parse_config(GOOD, "g.toml", out_dir="x")
    assert cfg.thetas_deg == (35.0, 90.0, 145.0) and cfg.out_dir == "x"
    assert cfg.model_entries[0].get("sizes") == (50,)
    assert cfg.model_entries[0].get("ridge") == 0.1  # the kind's default


@pytest.mark.parametrize(("data", "match"), [
    ({**GOOD, "modles": []}, r"\[top level\] has no key 'modles'; allowed: angles, data"),
    (with_("run", "wokers", 2), r"\[run\] has no key 'wokers'; allowed: dask, model_cache"),
    (with_("run", "workers", "two"), r"\[run\] workers must be an integer >= 1, got 'two'"),
    (with_("run", "workers", 0), r"\[run\] workers must be an integer >= 1, got 0"),
    (with_("run", "workers", True), r"\[run\] workers must be an integer"),
    (with_("run", "seeds", [1, "a"]), r"\[run\] seeds must be a non-empty list of integers"),
    (with_("protocol", "kind", "loao"), r"\[protocol\] kind must be one of printed-split, "
                                        r"leave-one-angle-out, n-printed, got 'loao'"),
    (with_("protocol", "n", [2]), r"\[protocol\] n is for kind = 'n-printed' only"),
    ({**GOOD, "protocol": {"kind": "n-printed"}}, r"n-printed' needs n"),
    ({**GOOD, "protocol": {"kind": "n-printed", "n": [0]}}, r"\[protocol\] n must be a "
                                                            r"non-empty list of integers >= 1"),
    (with_("angles", "score", "35:200:5"), r"\[angles\] score must be 'start:stop:step' or a "
                                           r"list of angles in degrees, each in 35..145"),
    (with_("angles", "score", [35, "x"]), r"\[angles\] score must be"),
    (with_("fea", "order", 3), r"\[fea\] order must be 1 or 2, got 3"),
    (with_("fea", "material", "steel"), r"\[fea\] material must be one of PROTOTYPE_TPU"),
    (with_("fea", "solver", {"rtoll": 1}), r"\[fea.solver\] has no key 'rtoll'"),
    (with_("fea", "solver", {"rtol": "small"}), r"\[fea.solver\] rtol must be a float"),
    (with_("data", "split_column", 3), r"\[data\] split_column must be a column name"),
    ({**GOOD, "models": [{"name": "E", "kind": "esm"}]},
     r"\[\[models\]\] #1 \(E\) kind must be one of esn, esn-tuned, lstm, windowed-linear, arx"),
    ({**GOOD, "models": [{"name": "E", "kind": "esn", "params": {"size": [5]}}]},
     r"params has no key 'size' for kind esn; allowed: sizes, n_folds"),
    ({**GOOD, "models": [{"name": "E", "kind": "esn", "params": {"sizes": [0]}}]},
     r"params.sizes must be a non-empty list, each an integer >= 1, got \[0\]"),
    ({**GOOD, "models": [{"name": "E", "kind": "esn", "params": {"sparsity": 1.0}}]},
     r"params.sparsity must be a number >= 0 and < 1, got 1.0"),
    ({**GOOD, "models": [{"name": "L", "kind": "lstm", "params": {"protocols": ["C"]}}]},
     r"params.protocols must be a non-empty list, each one of 'A', 'A-free', 'B'"),
    ({**GOOD, "models": [{"kind": "esn"}]}, r"\[\[models\]\] #1 needs a name"),
    ({**GOOD, "models": [{"name": "E", "kind": "esn", "colour": 1}]},
     r"\[\[models\]\] #1 has no key 'colour'; allowed: ensemble, kind, name, params"),
    ({**GOOD, "models": [{"name": "E", "kind": "esn", "ensemble": {"members": 0}}]},
     r"#1 \(E\) ensemble members must be an integer >= 1, got 0"),
    ({**GOOD, "models": [{"name": "E", "kind": "esn"}, {"name": "E", "kind": "arx"}]},
     r"model names must differ"),
])
def test_a_wrong_key_type_or_value_names_the_key_and_what_is_allowed(data, match):
    with pytest.raises(ConfigError, match=match) as info:
        parse_config(data, "bad.toml")
    assert str(info.value).startswith("bad.toml: ")
    assert "\n" not in str(info.value)


def test_not_toml_is_refused(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[run\nworkers = 2\n")
    with pytest.raises(ConfigError, match=r"c.toml: not valid TOML"):
        load_config(path)


def test_the_cli_prints_one_line_and_exits_2(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(textwrap.dedent("""
        [protocol]
        kind = "leave-one-angle-out"
        [[models]]
        name = "H"
        kind = "hybird"
    """))
    done = subprocess.run([sys.executable, "-m", "studies.cli", "study", "run", str(path),
                           "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("spatwin study: error: ") and "kind must be one of" in lines[0]
    assert not (tmp_path / "out").exists()


def test_the_study_generalisation_shorthand_reads_quick_toml(tmp_path):
    from studies.commands import study

    parser = argparse.ArgumentParser()
    study.add_arguments(parser)
    args = parser.parse_args(["generalisation", "--quick", "--out", str(tmp_path / "q"),
                              "--no-progress"])
    cfg = study._config(args)
    ref = load_config(config_path("quick"))
    assert cfg.model_entries == ref.model_entries and cfg.out_dir == str(tmp_path / "q")


def test_bench_profile_flag_picks_the_shipped_hard_bench(tmp_path):
    from studies.commands import study
    from studies.study_sources import load_experiment

    parser = argparse.ArgumentParser()
    study.add_arguments(parser)
    args = parser.parse_args(["generalisation", "--quick", "--bench-profile", "hard",
                              "--out", str(tmp_path / "q"), "--no-progress"])
    cfg = study._config(args)
    assert cfg.bench_profile == "hard" and cfg.model_entries == load_config(
        config_path("quick")).model_entries
    _, meta = load_experiment(cfg)
    assert meta["path"].endswith("bench_hard.parquet") and meta["bench_profile"] == "hard"
    assert meta["synthetic"] is True
    both = parser.parse_args(["generalisation", "--quick", "--bench-profile", "hard",
                              "--experiment", "mine.parquet", "--out", str(tmp_path / "q")])
    with pytest.raises(ConfigError, match="picks a shipped bench dataset, but a data path"):
        study._config(both)
