"""The package installs under one namespace and the command line starts."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_no_generic_top_level_modules():
    import seds_drake.diagrams
    import seds_drake.models
    import seds_drake.systems

    for mod in (seds_drake.systems, seds_drake.diagrams, seds_drake.models):
        assert mod.__name__.startswith("seds_drake.")


def test_every_package_folder_is_listed_in_pyproject():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    dirs = cfg["package-dir"]
    found = set()
    for pkg, folder in dirs.items():
        for init in (ROOT / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / folder)
            found.add(".".join([pkg, *rel.parts]))
    assert found <= listed, f"packages missing from pyproject.toml: {sorted(found - listed)}"


def test_cli_help_runs():
    out = subprocess.run(
        [sys.executable, "-m", "seds_drake.cli", "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "seds-drake" in out.stdout
