"""The results page's renderers, kept importable from here: they live in
:mod:`seds_drake.reporting.renderers`, grouped by the side that produces each result."""

from seds_drake.reporting.renderers import (
    RENDERERS,
    Section,
    generic_section,
    is_sweep_cell,
    sweep_rows,
)

__all__ = ["RENDERERS", "Section", "generic_section", "is_sweep_cell", "sweep_rows"]
