"""The code in README.md and docs/guide.md: every import resolves, and README's ten lines run."""

from __future__ import annotations

import ast
import importlib
import re
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", ROOT / "docs" / "guide.md"]
_BLOCK = re.compile(r"```python\n(.*?)```", re.DOTALL)


def _blocks(path: Path) -> list[str]:
    return _BLOCK.findall(path.read_text())


def _imports(code: str) -> list[tuple[str, str | None]]:
    """(module, name) for every import statement of a snippet (name None for ``import m``)."""
    found = []
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, ast.ImportFrom):
            found += [(node.module, alias.name) for alias in node.names]
        elif isinstance(node, ast.Import):
            found += [(alias.name, None) for alias in node.names]
    return found


def test_the_docs_have_python_snippets():
    for path in DOCS:
        assert _blocks(path), path


@pytest.mark.parametrize("path", DOCS, ids=[p.name for p in DOCS])
def test_every_import_in_the_docs_resolves(path):
    missing = []
    for code in _blocks(path):
        for module, name in _imports(code):
            try:
                imported = importlib.import_module(module)
                if name is not None and not hasattr(imported, name):
                    importlib.import_module(f"{module}.{name}")
            except ImportError as error:
                missing.append(f"{path.name}: from {module} import {name}: {error}")
    assert missing == []


def _ten_lines() -> str:
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Ten lines") :]
    return _BLOCK.search(section).group(1)


def test_the_ten_lines_are_ten_lines():
    lines = [line for line in _ten_lines().splitlines() if line.strip()]
    assert len(lines) <= 10, lines


@pytest.mark.slow
def test_the_readme_ten_lines_run(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        exec(compile(_ten_lines(), "README.md", "exec"), {"__name__": "readme"})
    assert (tmp_path / "seds_model.npz").is_file()
    final_error, peak_speed = (float(v) for v in capsys.readouterr().out.split())
    # The fast reach ends at the target (within 1 mm, as in test_reaching.py) and at scale 5
    # moves faster than the demonstrations (thesis 5.3.3: 1.63 m/s peak).
    assert final_error < 1e-3 and peak_speed > 1.0


MARKDOWN = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def _resolves(dotted: str) -> bool:
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        try:
            for attribute in parts[i:]:
                obj = getattr(obj, attribute)
        except AttributeError:
            return False
        return True
    return False


@pytest.mark.parametrize("path", MARKDOWN, ids=[str(p.relative_to(ROOT)) for p in MARKDOWN])
def test_the_docs_name_modules_and_files_that_exist(path):
    text = path.read_text()
    names = sorted(set(re.findall(r"\bseds_drake(?:\.\w+)+", text)))
    assert [n for n in names if not _resolves(n)] == []
    source = r"(?<![\w/.])((?:seds_drake|systems|diagrams|tests)/[\w/]+\.py)"
    files = sorted(set(re.findall(source, text)))
    assert [f for f in files if not (ROOT / f).is_file()] == []
    links = re.findall(r"\]\(([\w./-]+)(?:#[^)\s]*)?\)", text)
    local = [link for link in links if "://" not in link]
    assert [link for link in local if not (path.parent / link).exists()] == []



def test_the_code_points_to_docs_that_exist():
    sources = [p for folder in ("seds_drake", "systems", "diagrams", "tests")
               for p in sorted((ROOT / folder).rglob("*.py"))]
    dangling = []
    for path in sources:
        for doc in set(re.findall(r"\bdocs/[\w/.-]+\.md\b", path.read_text())):
            if not (ROOT / doc).is_file():
                dangling.append(f"{path.relative_to(ROOT)}: {doc}")
    assert dangling == []


def test_docstrings_are_numpy_style():
    # One style: "Parameters\n----------", not Google's "Args:" / "Returns:".
    sections = "Args|Arguments|Returns|Raises|Yields|Attributes|Example|Examples"
    google = re.compile(rf"^\s+({sections}):\s*$", re.MULTILINE)
    found = [str(p.relative_to(ROOT)) for folder in ("seds_drake", "systems", "diagrams")
             for p in sorted((ROOT / folder).rglob("*.py")) if google.search(p.read_text())]
    assert found == []
