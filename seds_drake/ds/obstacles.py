"""Convex obstacles in the robot frame and their distance functions Gamma.

An obstacle is a sphere, a box or a cylinder given by a dict of the scenario
schema (robot frame, metres, angles in degrees)::

    {name, shape: sphere|box|cylinder, center: [x, y, z], radius,
     size: [lx, ly, lz], length, rpy_deg: [r, p, y]}

(``radius`` for spheres and cylinders, ``size`` for boxes, ``length`` for
cylinders, whose axis is the rotated z axis; ``rpy_deg`` is optional and is
the rotation ``R = Rz(y) Ry(p) Rx(r)`` of the body axes in the robot frame,
Drake's roll-pitch-yaw convention).

Each obstacle is *grown* by ``m = tcp_radius + margin`` and described by a
distance function in its body coordinates ``y = R^T (x - c)``,

    Gamma(x) = S(y)^(1 / (2p)),

- sphere:   ``S = |y|^2 / a^2`` with ``a = r + m`` and p = 1, so
  ``Gamma = |x - c| / (r + m)``: the grown sphere exactly;
- box:      ``S = sum_i (y_i / a_i)^(2p)``, a superellipsoid (p =
  :data:`SUPERELLIPSOID_POWER`);
- cylinder: ``S = ((y_1^2 + y_2^2) / a_r^2)^p + (y_3 / a_z)^(2p)``, a
  rounded cylinder.

Gamma is a norm of ``y`` scaled per axis: homogeneous of degree 1
(``grad Gamma . (x - c) = Gamma``, Euler), convex, = 1 on the grown
boundary, > 1 outside, and ``S`` is a polynomial, so Gamma is C-infinity
everywhere but at the centre (the reference point of the modulation).  A box
is not smooth, so its Gamma is a smooth convex *cover*: the semi-axes are
``a_i = g_i + delta`` with ``g_i = l_i / 2 + m`` the half sizes of the box
grown by m along every axis and one common overshoot ``delta > 0`` chosen so
that ``S = 1`` exactly at the grown box's corners (``sum_i (g_i / a_i)^(2p)
= 1``).  The surface Gamma = 1 therefore encloses the grown box (a convex set
containing all eight corners of a box contains the box), and every point with
Gamma >= 1 lies at least m from the real box: it is outside the grown box, so
some ``|y_i| >= g_i``.  It stands out by delta beyond the grown box's face
centres (reported as :attr:`Obstacle.overshoot_m`).  The cylinder is handled
alike with the pair (radius, half length).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

__all__ = [
    "SHAPES",
    "SUPERELLIPSOID_POWER",
    "Obstacle",
    "ObstacleField",
    "field_from_scenario",
    "parse_obstacles",
    "rotation_from_rpy_deg",
]

#: The exponent p of the boxes' and cylinders' superellipsoids (Gamma^(2p) is a polynomial).
SUPERELLIPSOID_POWER = 4

#: Shape names and the keys each one takes beyond ``name``, ``shape``, ``center``, ``rpy_deg``.
SHAPES = {"sphere": ("radius",), "box": ("size",), "cylinder": ("radius", "length")}

_COMMON_KEYS = ("name", "shape", "center", "rpy_deg")
_ALL_KEYS = frozenset(_COMMON_KEYS) | {"radius", "size", "length"}
KIND = {"sphere": 0, "box": 1, "cylinder": 2}


def rotation_from_rpy_deg(rpy_deg) -> np.ndarray:
    """``R = Rz(yaw) Ry(pitch) Rx(roll)`` (body axes in the robot frame) from degrees."""
    r, p, y = np.deg2rad(np.asarray(rpy_deg, dtype=float))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return rz @ ry @ rx


@dataclass(frozen=True)
class Obstacle:
    """One convex obstacle as declared (not grown).

    Attributes
    ----------
    name : str
    shape : {"sphere", "box", "cylinder"}
    center : array (3,)
        Centre in the robot frame (m); the modulation's reference point.
    rotation : array (3, 3)
        Body axes in the robot frame (columns).
    radius : float
        Sphere or cylinder radius (m); 0 for a box.
    size : array (3,)
        Box edge lengths (m); zeros otherwise.
    length : float
        Cylinder length along its body z axis (m); 0 otherwise.
    rpy_deg : array (3,)
    """

    name: str
    shape: str
    center: np.ndarray
    rotation: np.ndarray
    radius: float
    size: np.ndarray
    length: float
    rpy_deg: np.ndarray

    def half_extents(self) -> np.ndarray:
        """Half sizes along the body axes (m), before growing."""
        if self.shape == "box":
            return 0.5 * self.size
        if self.shape == "cylinder":
            return np.array([self.radius, self.radius, 0.5 * self.length])
        return np.full(3, self.radius)

    def to_dict(self) -> dict:
        """The scenario dict this obstacle was read from (normalised)."""
        out = {"name": self.name, "shape": self.shape, "center": self.center.tolist()}
        if self.shape in ("sphere", "cylinder"):
            out["radius"] = self.radius
        if self.shape == "box":
            out["size"] = self.size.tolist()
        if self.shape == "cylinder":
            out["length"] = self.length
        out["rpy_deg"] = self.rpy_deg.tolist()
        return out


def _finite_positive(value, where: str, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{where}: {field} must be a number (m), got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{where}: {field} must be finite, got {value!r}")
    if value <= 0.0:
        raise ValueError(f"{where}: {field} must be > 0 (a degenerate size), got {value!r}")
    return value


def _triple(value, where: str, field: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: {field} must be 3 numbers, got {value!r}") from None
    if array.shape != (3,):
        raise ValueError(f"{where}: {field} must be 3 numbers [x, y, z], got {value!r}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{where}: {field} must be finite, got {value!r}")
    return array


def _one(entry, index: int) -> Obstacle:
    where = f"obstacles[{index}]"
    if not isinstance(entry, Mapping):
        raise ValueError(f"{where} must be a mapping with keys name, shape, center, ...")
    name = entry.get("name")
    if isinstance(name, str) and name:
        where = f"obstacle {name!r} (obstacles[{index}])"
    else:
        raise ValueError(f"{where}: name must be a non-empty string, got {name!r}")
    unknown = sorted(set(map(str, entry)) - _ALL_KEYS)
    if unknown:
        raise ValueError(
            f"{where}: unknown key {unknown[0]!r} (known: {', '.join(sorted(_ALL_KEYS))})"
        )
    shape = entry.get("shape")
    if shape is None:
        raise ValueError(f"{where}: shape is missing (one of {', '.join(SHAPES)})")
    if shape not in SHAPES:
        raise ValueError(f"{where}: shape must be one of {', '.join(SHAPES)}, got {shape!r}")
    for key in ("radius", "size", "length"):
        if key in entry and key not in SHAPES[shape]:
            raise ValueError(f"{where}: key {key!r} does not apply to a {shape}")
    for key in SHAPES[shape]:
        if key not in entry:
            raise ValueError(f"{where}: a {shape} needs {key!r}")
    if "center" not in entry:
        raise ValueError(f"{where}: center [x, y, z] (m) is missing")
    center = _triple(entry["center"], where, "center")
    rpy = _triple(entry.get("rpy_deg", [0.0, 0.0, 0.0]), where, "rpy_deg")
    radius = _finite_positive(entry["radius"], where, "radius") if "radius" in entry else 0.0
    length = _finite_positive(entry["length"], where, "length") if "length" in entry else 0.0
    size = np.zeros(3)
    if "size" in entry:
        size = _triple(entry["size"], where, "size")
        for axis, value in zip("xyz", size, strict=True):
            _finite_positive(float(value), where, f"size ({axis})")
    return Obstacle(name, shape, center, rotation_from_rpy_deg(rpy), radius, size, length, rpy)


def parse_obstacles(entries: Iterable[Mapping] | None) -> tuple[Obstacle, ...]:
    """Obstacles from scenario dicts, validated.

    Raises
    ------
    ValueError
        One line naming the obstacle and the field: unknown keys, keys of
        another shape, a missing field, NaN or infinite numbers, sizes <= 0,
        duplicate names.
    """
    if entries is None:
        return ()
    if isinstance(entries, Mapping) or isinstance(entries, (str, bytes)):
        raise ValueError("obstacles must be a list of mappings")
    out = tuple(_one(entry, i) for i, entry in enumerate(entries))
    names = [o.name for o in out]
    for name in names:
        if names.count(name) > 1:
            raise ValueError(f"obstacles: the name {name!r} is used twice")
    return out


def _overshoot(g: np.ndarray, power: int) -> float:
    """delta > 0 with ``sum_i (g_i / (g_i + delta))^power = 1`` (bisection, monotone)."""
    if len(g) == 1:
        return 0.0
    low, high = 0.0, float(g.max()) * (len(g) ** (1.0 / power))
    for _ in range(200):
        mid = 0.5 * (low + high)
        if np.sum((g / (g + mid)) ** power) > 1.0:
            low = mid
        else:
            high = mid
    return high


@dataclass(frozen=True)
class GrownObstacle:
    """An obstacle grown by m, as its Gamma sees it.

    Attributes
    ----------
    obstacle : Obstacle
    kind : int
        0 sphere, 1 box, 2 cylinder.
    semi_axes : array (3,)
        ``a`` of the module docstring (m).
    power : int
        p (1 for a sphere).
    overshoot_m : float
        How far Gamma = 1 stands out beyond the obstacle grown by m at the face centres.
    size_m : float
        The obstacle's largest semi-axis, the length scale of the attractor factor.
    """

    obstacle: Obstacle
    kind: int
    semi_axes: np.ndarray
    power: int
    overshoot_m: float
    size_m: float


def grow(obstacle: Obstacle, grow_m: float) -> GrownObstacle:
    """The superellipsoid parameters of ``obstacle`` grown by ``grow_m`` (see module docstring)."""
    half = obstacle.half_extents() + grow_m
    if obstacle.shape == "sphere":
        return GrownObstacle(obstacle, 0, half, 1, 0.0, float(half[0]))
    p = SUPERELLIPSOID_POWER
    if obstacle.shape == "box":
        delta = _overshoot(half, 2 * p)
        return GrownObstacle(obstacle, 1, half + delta, p, delta, float((half + delta).max()))
    delta = _overshoot(half[1:], 2 * p)
    axes = half + delta
    return GrownObstacle(obstacle, 2, axes, p, delta, float(axes.max()))


class ObstacleField:
    """Several grown obstacles and their Gamma functions, in the robot frame.

    Parameters
    ----------
    obstacles : iterable of dict or Obstacle
        Scenario dicts (validated by :func:`parse_obstacles`) or parsed obstacles.
    margin_m : float
        ``obstacle_margin_m``: the clearance kept between the TCP's sphere and
        each obstacle (>= 0).
    tcp_radius_m : float
        Radius of the sphere around the TCP point that must stay clear (>= 0).

    Every obstacle is grown by ``grow_m = tcp_radius_m + margin_m``.
    """

    def __init__(self, obstacles, margin_m: float = 0.0, tcp_radius_m: float = 0.0) -> None:
        items = list(obstacles or ())
        if all(isinstance(o, Obstacle) for o in items):
            parsed = tuple(items)
        else:
            parsed = parse_obstacles(items)
        for value, field in ((margin_m, "obstacle_margin_m"), (tcp_radius_m, "tcp_radius_m")):
            if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
                raise ValueError(f"{field} must be a number >= 0 (m), got {value!r}")
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{field} must be a finite number >= 0 (m), got {value!r}")
        self.obstacles = parsed
        self.margin_m = float(margin_m)
        self.tcp_radius_m = float(tcp_radius_m)
        self.grow_m = self.margin_m + self.tcp_radius_m
        self.grown = tuple(grow(o, self.grow_m) for o in parsed)

    def __len__(self) -> int:
        return len(self.obstacles)

    def __repr__(self) -> str:
        names = ", ".join(o.name for o in self.obstacles)
        return f"ObstacleField([{names}], grow_m={self.grow_m:g})"

    def packed(self, offset=None) -> tuple[np.ndarray, ...]:
        """The kernel's obstacle arrays: kind (N,), centre (N, 3), R (N, 3, 3), a (N, 3), p (N,),
        size (N,); centres shifted by ``offset`` (3,) (the robot frame to model coordinates)."""
        n = len(self.grown)
        shift = np.zeros(3) if offset is None else np.asarray(offset, dtype=float)
        kind = np.array([g.kind for g in self.grown], dtype=np.int64)
        centre = np.array([g.obstacle.center + shift for g in self.grown]).reshape(n, 3)
        rot = np.array([g.obstacle.rotation for g in self.grown]).reshape(n, 3, 3)
        axes = np.array([g.semi_axes for g in self.grown]).reshape(n, 3)
        power = np.array([g.power for g in self.grown], dtype=np.int64)
        size = np.array([g.size_m for g in self.grown], dtype=float)
        return kind, centre, np.ascontiguousarray(rot), axes, power, size

    def gamma(self, x) -> np.ndarray:
        """Gamma of every obstacle at points ``x`` (..., 3): shape (..., N)."""
        x = np.asarray(x, dtype=float)
        out = np.empty(x.shape[:-1] + (len(self.grown),))
        for i, g in enumerate(self.grown):
            y = (x - g.obstacle.center) @ g.obstacle.rotation
            u = y / g.semi_axes
            p = g.power
            if g.kind == 2:
                s = (u[..., 0] ** 2 + u[..., 1] ** 2) ** p + u[..., 2] ** (2 * p)
            else:
                s = np.sum(u ** (2 * p), axis=-1)
            out[..., i] = s ** (0.5 / p)
        return out

    def min_gamma(self, x) -> np.ndarray:
        """``min_i Gamma_i(x)`` (inf without obstacles), shape (...)."""
        g = self.gamma(x)
        return g.min(axis=-1) if g.shape[-1] else np.full(g.shape[:-1], np.inf)

    def inside(self, x, name: str = "point") -> str | None:
        """None if ``x`` (3,) is clear of every grown obstacle (Gamma > 1), else one line why."""
        g = self.gamma(np.asarray(x, dtype=float))
        bad = np.flatnonzero(~(g > 1.0))
        if bad.size == 0:
            return None
        o = self.obstacles[bad[0]]
        return (
            f"the {name} {np.round(np.asarray(x, float), 4).tolist()} lies inside obstacle "
            f"{o.name!r} or its margin (Gamma = {g[bad[0]]:.3g} <= 1; grown by "
            f"{self.grow_m:g} m)"
        )

    def overlapping_pairs(self) -> list[tuple[str, str]]:
        """Pairs of grown obstacles whose regions Gamma < 1 intersect.

        For each pair, ``min Gamma_i(x)`` subject to ``Gamma_j(x) <= 1`` (a
        convex program, solved by SLSQP from j's centre) is below 1 exactly
        when they overlap; touching counts as overlapping.
        """
        from scipy.optimize import minimize

        pairs = []
        for i in range(len(self.grown)):
            for j in range(i + 1, len(self.grown)):

                def gi(x, i=i):
                    return float(self.gamma(x)[i])

                def constraint(x, j=j):
                    return 1.0 - float(self.gamma(x)[j])

                start = self.grown[j].obstacle.center
                if gi(start) <= 1.0 or constraint(self.grown[i].obstacle.center) >= 0.0:
                    pairs.append((self.obstacles[i].name, self.obstacles[j].name))
                    continue
                res = minimize(
                    gi, start, method="SLSQP", constraints=[{"type": "ineq", "fun": constraint}],
                    options={"ftol": 1e-12, "maxiter": 200},
                )  # fmt: skip
                if constraint(res.x) >= -1e-9 and res.fun <= 1.0 + 1e-9:
                    pairs.append((self.obstacles[i].name, self.obstacles[j].name))
        return pairs


def field_from_scenario(scenario: Mapping, tcp_radius_m: float = 0.0) -> ObstacleField:
    """The :class:`ObstacleField` of a scenario mapping's ``obstacles`` and ``obstacle_margin_m``.

    Both keys are optional (no obstacles; margin 0).  Other keys are ignored
    (they belong to the scenario).  Errors are one line naming the field.
    """
    if not isinstance(scenario, Mapping):
        raise ValueError(f"a scenario must be a mapping, got {type(scenario).__name__}")
    margin = scenario.get("obstacle_margin_m", 0.0)
    if isinstance(margin, bool) or not isinstance(margin, (int, float)):
        raise ValueError(f"obstacle_margin_m must be a number >= 0 (m), got {margin!r}")
    return ObstacleField(
        parse_obstacles(scenario.get("obstacles")), margin_m=margin, tcp_radius_m=tcp_radius_m
    )
