"""Records for demonstrations and pre-processed training sets."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

MIN_SAMPLES = 5
"""A demonstration needs at least this many samples to be differentiated and smoothed."""


def _as_finite_array(name: str, value, ndim: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != ndim:
        raise ValueError(f"{name} must be {ndim}-D, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        n_bad = int(np.count_nonzero(~np.isfinite(arr)))
        raise ValueError(f"{name} contains {n_bad} NaN or infinite values")
    return arr


@dataclass(frozen=True)
class Demonstration:
    """One demonstrated motion, uniformly or non-uniformly sampled.

    Attributes
    ----------
    t : array of shape (T,)
        Time stamps in seconds, strictly increasing.
    x : array of shape (T, d)
        Positions (data units: metres for robot sets, millimetres for LASA).
    x_dot : array of shape (T, d)
        Velocities in data units per second.
    q : array of shape (T, 4) or None
        Orientations as unit quaternions, scalar first (w, x, y, z).
    name : str
        Where it came from (for messages and plots).
    """

    t: np.ndarray
    x: np.ndarray
    x_dot: np.ndarray
    q: np.ndarray | None = None
    name: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        t = _as_finite_array("t", self.t, 1)
        x = _as_finite_array("x", self.x, 2)
        x_dot = _as_finite_array("x_dot", self.x_dot, 2)
        label = f" ({self.name})" if self.name else ""
        if len(t) < MIN_SAMPLES:
            raise ValueError(
                f"demonstration{label} has {len(t)} samples; at least {MIN_SAMPLES} are needed"
            )
        if x.shape[0] != len(t) or x_dot.shape != x.shape:
            raise ValueError(
                f"demonstration{label}: t {t.shape}, x {x.shape} and x_dot {x_dot.shape} "
                "must have the same number of rows and x, x_dot the same shape"
            )
        dt = np.diff(t)
        if np.any(dt <= 0):
            i = int(np.argmax(dt <= 0))
            raise ValueError(
                f"demonstration{label}: time stamps must be strictly increasing "
                f"(t[{i}]={t[i]!r}, t[{i + 1}]={t[i + 1]!r})"
            )
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "x_dot", x_dot)
        if self.q is not None:
            q = _as_finite_array("q", self.q, 2)
            if q.shape != (len(t), 4):
                raise ValueError(
                    f"demonstration{label}: q must have shape ({len(t)}, 4), got {q.shape}"
                )
            norms = np.linalg.norm(q, axis=1)
            if np.any(norms < 1e-9):
                n_zero = int(np.count_nonzero(norms < 1e-9))
                raise ValueError(f"demonstration{label}: {n_zero} quaternions have zero norm")
            if np.any(np.abs(norms - 1.0) > 1e-3):
                raise ValueError(
                    f"demonstration{label}: quaternions must be unit length "
                    f"(norms range {norms.min():.4g}..{norms.max():.4g})"
                )
            object.__setattr__(self, "q", q / norms[:, None])

    @property
    def dim(self) -> int:
        """Spatial dimension d."""
        return self.x.shape[1]

    def __len__(self) -> int:
        return len(self.t)


@dataclass(frozen=True)
class Dataset:
    """Stacked training tuples from several demonstrations.

    Attributes
    ----------
    x : array of shape (N, d)
        Positions relative to the attractor (xi = x - x*).
    x_dot : array of shape (N, d)
        Velocities.
    demo_index : array of shape (N,), int
        Index of the demonstration each row came from.
    t : array of shape (N,)
        Time stamp of each row within its demonstration (seconds).
    q : array of shape (N, 4) or None
        Orientations, when every demonstration had them.
    """

    x: np.ndarray
    x_dot: np.ndarray
    demo_index: np.ndarray
    t: np.ndarray
    q: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.x)
        for name in ("x_dot", "demo_index", "t"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"Dataset.{name} has {len(getattr(self, name))} rows, x has {n}")

    @property
    def n_demos(self) -> int:
        return int(self.demo_index.max()) + 1 if len(self.demo_index) else 0

    def demos(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The rows of each demonstration, as a list of (x, x_dot) pairs, in order."""
        return [
            (self.x[self.demo_index == i], self.x_dot[self.demo_index == i])
            for i in range(self.n_demos)
        ]

    def __len__(self) -> int:
        return len(self.x)
