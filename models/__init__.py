"""Robot and scene models. Installed as :mod:`seds_drake.models`."""

from __future__ import annotations

from pathlib import Path

URDF_DIR = Path(__file__).resolve().parent / "urdf"


def urdf_path(name: str) -> Path:
    """Absolute path of ``models/urdf/<name>``; raises FileNotFoundError naming the choices."""
    path = URDF_DIR / name
    if not path.is_file():
        available = sorted(p.name for p in URDF_DIR.glob("*") if p.is_file())
        raise FileNotFoundError(f"no model {name!r} in {URDF_DIR}; available: {available}")
    return path
