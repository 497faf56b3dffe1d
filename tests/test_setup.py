"""The install's own files: the lock covers pyproject's ranges, and sfepy imports quietly."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]


def _locked() -> dict[str, Version]:
    pins = {}
    for line in (ROOT / "requirements.lock").read_text().splitlines():
        if line and not line.startswith((" ", "#")):
            name, _, ver = line.partition("==")
            pins[canonicalize_name(name)] = Version(ver.strip())
    return pins


def test_every_dependency_of_pyproject_is_pinned_in_the_lock_within_its_range():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    wanted = project["dependencies"] + project["optional-dependencies"]["dev"]
    pins = _locked()
    for spec in map(Requirement, wanted):
        name = canonicalize_name(spec.name)
        assert name in pins, f"{spec.name} is in pyproject.toml but not in requirements.lock"
        assert spec.specifier.contains(pins[name], prereleases=True), (
            f"requirements.lock pins {name}=={pins[name]}, outside pyproject's {spec}; "
            "run `make lock`"
        )


def test_sfepy_build_tools_are_pinned_and_scikit_build_is_below_1():
    pins = {}
    for line in (ROOT / "build-constraints.txt").read_text().splitlines():
        if line and not line.startswith("#"):
            name, _, ver = line.partition("==")
            pins[canonicalize_name(name)] = Version(ver)
    for tool in ("scikit-build", "setuptools", "cmake", "ninja", "cython", "numpy"):
        assert tool in pins, f"build-constraints.txt does not pin {tool}"
    assert pins["scikit-build"] < Version("1")  # sfepy's setup.py imports skbuild.command


def test_importing_the_solver_prints_no_jax_note():
    done = subprocess.run(
        [sys.executable, "-c", "import fea.problem"], capture_output=True, text=True, check=True,
        cwd=ROOT,
    )
    assert "jax" not in (done.stdout + done.stderr).lower()
