"""Records for demonstrations and pre-processed training sets."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from seds_drake.core.units import as_units, units_per_metre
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
    x_dot : array of shape (T, d), optional
        Velocities in data units per second.  Omitted (None), they are computed
        from the time stamps: second-order central differences
        (``numpy.gradient(x, t, edge_order=2)``, exact for quadratics also on
        uneven stamps).  :func:`~seds_drake.data.preprocess.preprocess`
        recomputes velocities from the smoothed positions in any case, so
        ``x_dot`` only matters for plots of the raw demonstrations.
    q : array of shape (T, 4) or None
        Orientations as unit quaternions, scalar first (w, x, y, z).
    name : str
        Where it came from (for messages and plots).
    """

    t: np.ndarray
    x: np.ndarray
    x_dot: np.ndarray | None = None
    q: np.ndarray | None = None
    name: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        label = f" ({self.name})" if self.name else ""
        where = f"demonstration{label}: " if label else ""
        t = as_times(self.t, f"{where}t", min_samples=MIN_SAMPLES)
        x = as_samples(self.x, f"{where}x")
        if x.shape[0] != len(t):
            raise ValueError(
                f"demonstration{label}: t has {len(t)} rows but x has {x.shape[0]}"
            )
        if self.x_dot is None:
            x_dot = np.gradient(x, t, axis=0, edge_order=2)
        else:
            x_dot = as_samples(self.x_dot, f"{where}x_dot")
        if x_dot.shape != x.shape:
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
    units : {"m", "cm", "mm"}
        Length unit of the positions (time is always in seconds).
    attractor : array of shape (d,) or None
        The attractor in the demonstrations' own frame: the mean of their end
        points (before the shift to the origin); None when not known.
    """

    x: np.ndarray
    x_dot: np.ndarray
    demo_index: np.ndarray
    t: np.ndarray
    q: np.ndarray | None = None
    units: str = "m"
    attractor: np.ndarray | None = None

    def __post_init__(self) -> None:
        as_units(self.units, "Dataset.units")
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

    def start_region(self) -> np.ndarray:
        """The axis-aligned box of the demonstrations' start points, in model coordinates.

        A start point is the first training row of a demo (after the speed
        trimming of pre-processing), relative to its attractor (xi = x - x*).
        The box is tight (no padding).

        Returns
        -------
        array of shape (2, d)
            Row 0 the lower corner, row 1 the upper corner, in data units.
        """
        if not len(self.x):
            raise ValueError("the data set is empty: it has no start points")
        starts = np.array([self.x[np.flatnonzero(self.demo_index == i)[0]]
                           for i in np.unique(self.demo_index)])
        return np.vstack([starts.min(axis=0), starts.max(axis=0)])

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


def convert_units(demos: Demonstration | Iterable[Demonstration], from_units: str,
                  to_units: str) -> list[Demonstration]:
    """Demonstrations with positions and velocities converted from one length unit to another.

    Parameters
    ----------
    demos : Demonstration or sequence of them
    from_units, to_units : {"m", "cm", "mm"}

    Returns
    -------
    list of Demonstration
        ``x`` and ``x_dot`` multiplied by ``units_per_metre(to) / units_per_metre(from)``;
        ``t``, ``q`` and the names unchanged.
    """
    factor = units_per_metre(to_units) / units_per_metre(from_units)
    return [Demonstration(t=d.t, x=d.x * factor, x_dot=d.x_dot * factor, q=d.q, name=d.name)
            for d in as_demonstrations(demos)]


def record_task(model, data: Dataset):
    """Record on a fitted model what its model file should keep of its data set; returns it.

    Sets three attributes that :meth:`seds_drake.ds.seds.SEDS.save` writes
    (model file format version 2) and :meth:`~seds_drake.ds.seds.SEDS.load`
    reads back:

    - ``units_``: the length unit of the data (``data.units``);
    - ``start_region_``: array (2, d), :meth:`Dataset.start_region`, the box
      of the start points relative to the attractor (model coordinates);
    - ``data_attractor_``: array (d,), the attractor in the data's own frame
      (``data.attractor``), or None.

    Parameters
    ----------
    model : a fitted motion model with ``n_features_in_`` (e.g. SEDS).
    data : the Dataset it was trained on.
    """
    dim = getattr(model, "n_features_in_", None)
    if dim is not None and dim != data.x.shape[1]:
        raise ValueError(f"the model is {dim}-D but the data set is {data.x.shape[1]}-D")
    model.units_ = data.units
    model.start_region_ = data.start_region()
    model.data_attractor_ = None if data.attractor is None else np.array(data.attractor, float)
    return model
