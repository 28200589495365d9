"""Records for demonstrations and pre-processed training sets."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from seds_drake.core.validation import as_samples, as_times, as_unit_quaternions

MIN_SAMPLES = 5
"""A demonstration needs at least this many samples to be differentiated and smoothed."""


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
        label = f" ({self.name})" if self.name else ""
        where = f"demonstration{label}: " if label else ""
        t = as_times(self.t, f"{where}t", min_samples=MIN_SAMPLES)
        x = as_samples(self.x, f"{where}x")
        x_dot = as_samples(self.x_dot, f"{where}x_dot")
        if x.shape[0] != len(t) or x_dot.shape != x.shape:
            raise ValueError(
                f"demonstration{label}: t {t.shape}, x {x.shape} and x_dot {x_dot.shape} "
                "must have the same number of rows and x, x_dot the same shape"
            )
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "x_dot", x_dot)
        if self.q is not None:
            q = as_samples(self.q, f"{where}q")
            if q.shape != (len(t), 4):
                raise ValueError(
                    f"demonstration{label}: q must have shape ({len(t)}, 4), got {q.shape}"
                )
            object.__setattr__(self, "q", as_unit_quaternions(q, f"{where}q"))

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


def as_demonstrations(demos: Demonstration | Iterable[Demonstration]) -> list[Demonstration]:
    """One Demonstration or a non-empty sequence of them, all of one dimension, as a list.

    Raises
    ------
    ValueError
        For no demonstrations, an item that is not a :class:`Demonstration`,
        or demonstrations of different dimensions.
    """
    if isinstance(demos, Demonstration):
        demos = [demos]
    demos = list(demos)
    if not demos:
        raise ValueError("no demonstrations given")
    for i, d in enumerate(demos):
        if not isinstance(d, Demonstration):
            raise ValueError(f"demos[{i}] is a {type(d).__name__}, not a Demonstration")
    dims = {d.dim for d in demos}
    if len(dims) != 1:
        raise ValueError(f"demonstrations have different dimensions {sorted(dims)}")
    return demos
