"""The results page: every JSON result of a folder rendered as one markdown page.

:func:`build_page` reads every ``*.json`` and ``*.jsonl`` file of a folder
(default ``docs/results/``), picks a renderer per kind of result (a bench's
topic or the command's name, :mod:`seds_drake.reporting.renderers`) and makes
one page with a section per file.  Each section ends in the command, date and
machine that made it (:mod:`seds_drake.core.provenance`), so that no number on
the page is typed by hand and none is shown without its machine.

Machines of this kind differ several times in speed from one day to the
next, so a benchmark's verdict is a ratio measured side by side in one run;
the benchmark tables lead with those ratios.
"""

from __future__ import annotations

import json
import os
import shlex
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from seds_drake.core.jsonio import restore_nonfinite
from seds_drake.core.provenance import PROVENANCE_KEYS
from seds_drake.reporting.renderers import RENDERERS, generic_section, is_sweep_cell

#: The folder the page is built from, and the page, relative to the project root.
DEFAULT_DIR = Path("docs/results")
DEFAULT_PAGE = Path("docs/results.md")

#: Sub-commands whose next word names what they ran: "bench seds", "study jerk-map".
_TOPIC_COMMANDS = ("bench", "study")


class ResultsWarning(UserWarning):
    """A file of the results folder could not be read or rendered as its kind."""


# ------------------------------------------------------------------ reading the folder


class ResultsFileError(ValueError):
    """A file of the results folder is not a JSON result; the message names the file."""


@dataclass
class Result:
    """One file of the results folder.

    Attributes
    ----------
    path : Path
    data : dict or list of dict
        The JSON object of a ``.json`` file, or the records of a ``.jsonl`` file.
    kind : str
        What made it: ``"bench seds"``, ``"scenario"``, ``"study jerk-map"``, ...;
        ``"unknown"`` when the file does not say.
    """

    path: Path
    data: Any
    kind: str = field(init=False)

    def __post_init__(self) -> None:
        self.kind = kind_of(self.data)

    @property
    def provenances(self) -> list[dict]:
        """The provenance of the object, or of every record of a JSON-lines file."""
        items = self.data if isinstance(self.data, list) else [self.data]
        return [{k: item.get(k) for k in PROVENANCE_KEYS} for item in items]


def _command_kind(command: str) -> str | None:
    try:
        words = shlex.split(command)
    except ValueError:
        words = command.split()
    if len(words) < 2:
        return None
    sub = words[1]
    if sub in _TOPIC_COMMANDS and len(words) > 2 and not words[2].startswith("-"):
        return f"{sub} {words[2]}"
    return sub


def kind_of(data: Any) -> str:
    """What made a result: ``"bench TOPIC"`` from a bench's topic, else its command's name."""
    items = data if isinstance(data, list) else [data]
    first = items[0] if items else {}
    if isinstance(first.get("topic"), str):
        return f"bench {first['topic']}"
    for item in items:
        if isinstance(item.get("command"), str):
            kind = _command_kind(item["command"])
            if kind:
                return kind
    if isinstance(data, list) and data and all(is_sweep_cell(r) for r in data):
        return "sweep"
    return "unknown"


def _json_error(path: Path, err: json.JSONDecodeError, line: int | None = None) -> str:
    where = f"line {line if line is not None else err.lineno}"
    if line is None:
        where += f", column {err.colno}"
    return f"{path}: not valid JSON ({err.msg} at {where})"


def _is_run_log_header(record: dict) -> bool:
    """Whether ``record`` is the first line of a run log, which marks the file and holds no
    result (:data:`seds_drake.studies.run_log.HEADER`)."""
    return set(record) == {"format", "version"} and record["format"] == "seds-drake-run-log"


def read_result(path: str | os.PathLike) -> Result:
    """Read one ``.json`` result (an object) or ``.jsonl`` file (one object per line).

    Lines of a JSON-lines file that are not objects (a write cut short, a
    stray line) are left out with a :class:`ResultsWarning` naming the file
    and line; a run log's header line is skipped.

    Non-finite numbers, written as the strings ``"inf"``, ``"-inf"`` and
    ``"nan"`` (:mod:`seds_drake.core.jsonio`), are read back as floats.

    Raises
    ------
    ResultsFileError
        The file is not valid JSON, not an object, or holds no records.
    OSError
        The file cannot be read.
    """
    path = Path(path)
    text = path.read_text()
    if path.suffix == ".jsonl":
        records = []
        for number_, line in enumerate(text.splitlines(), start=1):
            if not line.strip():
                continue
            try:
                record = json.loads(line)
            except json.JSONDecodeError as err:
                warnings.warn(_json_error(path, err, number_) + "; line left out",
                              ResultsWarning, stacklevel=2)
                continue
            if not isinstance(record, dict):
                warnings.warn(f"{path}: line {number_} is not a JSON object; left out",
                              ResultsWarning, stacklevel=2)
                continue
            if _is_run_log_header(record):
                continue
            records.append(restore_nonfinite(record))
        if not records:
            raise ResultsFileError(f"{path}: no JSON records (one object per line)")
        return Result(path, records)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise ResultsFileError(_json_error(path, err)) from None
    if not isinstance(data, dict):
        raise ResultsFileError(
            f"{path}: a result is a JSON object, this file holds a {type(data).__name__}"
        )
    return Result(path, restore_nonfinite(data))


def read_folder(folder: str | os.PathLike) -> tuple[list[Result], list[str]]:
    """Every ``*.json`` and ``*.jsonl`` result in ``folder`` (not its sub-folders), by name.

    Returns
    -------
    results : list of Result
    skipped : list of str
        One message per file that could not be read; each is also issued as
        a :class:`ResultsWarning`.
    """
    folder = Path(folder)
    paths = sorted(p for p in folder.iterdir() if p.suffix in (".json", ".jsonl") and p.is_file())
    results, skipped = [], []
    for path in paths:
        try:
            results.append(read_result(path))
        except (ResultsFileError, OSError, UnicodeDecodeError) as err:
            message = str(err) if isinstance(err, ResultsFileError) else f"{path}: {err}"
            skipped.append(f"{message}; left out of the page")
            warnings.warn(skipped[-1], ResultsWarning, stacklevel=2)
    return results, skipped


# ------------------------------------------------------------------ provenance lines


def _date(created: Any) -> str:
    if not isinstance(created, str):
        return "date not recorded"
    try:
        when = datetime.fromisoformat(created.replace("Z", "+00:00"))
    except ValueError:
        return created
    return when.astimezone(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


def _machine_text(m: Any) -> str:
    if not isinstance(m, dict):
        return "machine not recorded"
    parts = [f"{m.get('cpu_count', '?')} cores", str(m.get("platform", "platform not recorded"))]
    extra = []
    if m.get("python"):
        extra.append(f"Python {m['python']}")
    if m.get("blas_threads"):
        threads = m["blas_threads"]
        extra.append(f"BLAS on {threads} thread{'s' if threads != 1 else ''}")
    text = ", ".join(parts)
    return f"{text} ({', '.join(extra)})" if extra else text


def provenance_lines(result: Result) -> list[str]:
    """One line per distinct command and machine: "`command` — date, N cores, platform"."""
    groups: dict[tuple, list[str]] = {}
    for p in result.provenances:
        key = (p.get("command"), json.dumps(p.get("machine"), sort_keys=True))
        groups.setdefault(key, []).append(p.get("created"))
    lines = []
    for (command, machine_json), dates in groups.items():
        m = json.loads(machine_json)
        if command is None and m is None:
            lines.append(
                f"`{result.path.name}` does not name the command, date or machine that made it."
            )
            continue
        shown = sorted({_date(d) for d in dates})
        when = shown[0] if len(shown) == 1 else f"{shown[0]} to {shown[-1]}"
        count = f" ({len(dates)} records)" if isinstance(result.data, list) else ""
        lines.append(
            f"`{command or 'command not recorded'}` — {when}, {_machine_text(m)}{count}"
        )
    return lines


# ------------------------------------------------------------------ the page


def render_result(result: Result) -> str:
    """One section of the page: title, what it measures, tables, and where it came from.

    A result whose renderer fails on its layout (a key missing or of another
    type) is shown as a generic key/value table, with a :class:`ResultsWarning`.
    """
    renderer = RENDERERS.get(result.kind, generic_section)
    try:
        section = renderer(result.data)
    except (KeyError, TypeError, ValueError, AttributeError, IndexError) as err:
        warnings.warn(
            f"{result.path}: not laid out as a {result.kind} result "
            f"({type(err).__name__}: {err}); shown as a plain table",
            ResultsWarning,
            stacklevel=2,
        )
        section = generic_section(result.data)
        section.title = f"{result.kind} (as found)"
    if renderer is generic_section and result.kind != "unknown":
        section.title = f"`{result.kind}`"
    lines = [f"## {section.title}", "", section.what, ""]
    for block in section.blocks:
        lines += [block, ""]
    made = provenance_lines(result)
    lines.append(f"From `{result.path.name}`: " + made[0] if len(made) == 1
                 else f"From `{result.path.name}`:")
    if len(made) > 1:
        lines += [f"- {m}" for m in made]
    return "\n".join(lines) + "\n"


def _order(result: Result) -> tuple:
    kinds = list(RENDERERS)
    rank = kinds.index(result.kind) if result.kind in kinds else len(kinds)
    return rank, result.path.name


def render_page(results: Sequence[Result], folder: str | os.PathLike = DEFAULT_DIR) -> str:
    """The results page: a header, then one section per result in a fixed order of kinds."""
    where = Path(folder).as_posix().rstrip("/") + "/"
    head = [
        "# Results",
        "",
        f"Generated by `seds-drake results` from the files in `{where}`; every table names "
        "the command that made it, when, and the machine. Do not edit this page: run "
        "`make results` to measure again, or the named command to redo one table, then "
        "`seds-drake results`.",
        "",
        "Machines of this kind differ several times in speed from one day to the next, so "
        "a benchmark's verdict is the ratio of two things measured side by side in one run; "
        "the benchmark tables lead with those ratios, and their absolute times hold for the "
        "named machine on that day only.",
        "",
    ]
    ordered = sorted(results, key=_order)
    if not ordered:
        head += [f"No results in `{where}` yet: `make results` writes them.", ""]
    sections = [render_result(r) for r in ordered]
    studies = [i for i, r in enumerate(ordered) if r.kind == "random-starts"]
    if len(studies) > 1:  # the studies side by side, before the first of them
        sections.insert(studies[0], _comparison([ordered[i] for i in studies]))
    return "\n".join(head) + "".join("\n" + s for s in sections)


def _comparison(results: Sequence[Result]) -> str:
    from seds_drake.reporting.renderers.random_starts import render_random_start_comparison

    section = render_random_start_comparison([(r.path.name, r.data) for r in results])
    return "\n".join([f"## {section.title}", "", section.what, "", *section.blocks, ""])


@dataclass
class Page:
    """A rendered page and what went into it."""

    text: str
    results: list[Result]
    skipped: list[str]


def build_page(folder: str | os.PathLike = DEFAULT_DIR) -> Page:
    """Read every result in ``folder`` and render the page.

    Files that cannot be read are left out, each with a :class:`ResultsWarning`
    naming it (also listed in ``Page.skipped``).
    """
    results, skipped = read_folder(folder)
    return Page(render_page(results, folder), results, skipped)
