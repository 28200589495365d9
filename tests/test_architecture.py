"""The layer rules of docs/architecture.md, read from the source's import statements."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Source folder -> the package name it is installed as.
PACKAGES = {
    ROOT / "seds_drake": "seds_drake",
    ROOT / "systems": "seds_drake.systems",
    ROOT / "diagrams": "seds_drake.diagrams",
}


def _modules():
    for folder, package in PACKAGES.items():
        for path in sorted(folder.rglob("*.py")):
            parts = path.relative_to(folder).with_suffix("").parts
            name = ".".join((package, *parts)).removesuffix(".__init__")
            yield name, path


def _imports(path: Path) -> set[str]:
    """Every module named by an import statement in ``path`` (at any depth)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


MODULES = dict(_modules())


def _under(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def _violations(owner_filter, forbidden: tuple[str, ...]) -> list[str]:
    found = []
    for name, path in MODULES.items():
        if not owner_filter(name):
            continue
        for imported in sorted(_imports(path)):
            if any(_under(imported, f) for f in forbidden):
                found.append(f"{name} imports {imported}")
    return found


def test_the_modules_are_found():
    assert "seds_drake.ds.seds" in MODULES
    assert "seds_drake.systems.esp_controller" in MODULES
    assert "seds_drake.diagrams.reaching" in MODULES


def test_numba_only_in_the_kernel_layer():
    assert _violations(lambda n: not _under(n, "seds_drake.kernels"), ("numba",)) == []


def test_core_does_not_import_systems_or_diagrams():
    def core(name):
        return not any(
            _under(name, p)
            for p in (
                "seds_drake.systems",
                "seds_drake.diagrams",
                "seds_drake.commands",
                "seds_drake.bench",
                "seds_drake.cli",
            )
        )

    assert _violations(core, ("seds_drake.systems", "seds_drake.diagrams")) == []


def test_systems_do_not_import_wiring_or_commands():
    upward = ("seds_drake.diagrams", "seds_drake.commands", "seds_drake.bench", "seds_drake.cli")
    assert _violations(lambda n: _under(n, "seds_drake.systems"), upward) == []


def test_diagrams_do_not_import_commands():
    upward = ("seds_drake.commands", "seds_drake.bench", "seds_drake.cli")
    assert _violations(lambda n: _under(n, "seds_drake.diagrams"), upward) == []


def test_kernels_do_not_import_pydrake_or_the_math():
    def kernel(name):
        return _under(name, "seds_drake.kernels")

    found = [
        v
        for v in _violations(kernel, ("pydrake", "seds_drake"))
        if " imports seds_drake.kernels" not in v
    ]
    assert found == []


def test_argparse_only_in_the_command_line():
    def not_command_line(name):
        # Benchmarks declare their options for `seds-drake bench TOPIC`.
        return not any(
            _under(name, p) for p in ("seds_drake.commands", "seds_drake.bench", "seds_drake.cli")
        )

    assert _violations(not_command_line, ("argparse",)) == []
