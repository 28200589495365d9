"""Link clearance: a repulsive null-space joint velocity that keeps the arm's links off obstacles.

The obstacle modulation (:mod:`seds_drake.ds.modulation`) keeps the TCP
*reference* out of the grown obstacles; nothing in it sees the links.  This
module adds a null-space task for them (docs/design/link-clearance.md):

- each link is covered by spheres fixed on its body frame (``spheres``, one row
  ``[chain row, p_M (3), radius]``; ``seds_drake.diagrams.link_clearance`` builds
  them from the links' visual shapes);
- ``d_so = dist(c_s, O_o) - r_s`` is the signed distance from sphere s to the
  real (not grown) obstacle o (:func:`signed_distance`: exact for spheres,
  boxes and finite cylinders; ``n_so`` its gradient in ``c_s``, a unit vector
  outside the obstacle);
- the potential ``U(q) = k sum_so u(d_so)`` with ``u(d) = (d0 / 4) (1 - d / d0)^4`` for
  ``0 <= d < d0``, 0 from the influence distance ``d0`` on, and ``u(d) = d0 / 4 - d`` for
  ``d < 0`` (a penetrating sphere is pushed with the bounded strength 1) is C^3 at ``d0``
  and C^1 at 0, and the clearance velocity is its descent direction

      q'_c = -dU/dq = k sum_so phi(d_so) J_s^T n_so,
      phi(d) = (1 - max(d, 0) / d0)^3 for d < d0, 0 beyond,

  with ``J_s`` the translational Jacobian of sphere s's centre.  It is added to
  the null-space PD's velocity (5.6a), so the mapper projects it with the task's
  null-space projector: the TCP task is unchanged (up to the DLS leak of the
  projector), and a link near an obstacle moves away from it where the arm's
  redundancy allows.

Its time derivatives along the measured motion are added to the PD's (5.6b-c):
q'_c is a function of q alone, evaluated on the polynomial
``q(t + tau) = q + q' tau + q'' tau^2 / 2 + q''' tau^3 / 6`` (q'''' taken as zero, as
NullSpacePD does) at ``tau = -2h .. 2h`` and differentiated by five-point central
stencils (``step_s = h``, 2 ms): O(h^4) for the acceleration and jerk, O(h^2) for
the snap; not exact, and only O(h) accurate where a sphere crosses a box's or a
cylinder's face/edge/corner regions (its distance is C^1 there) or d = 0.

:func:`clearance_velocity` is the numpy reference of the kernel
:func:`seds_drake.kernels.link_clearance.clearance_velocity`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from seds_drake.core.validation import as_positive

__all__ = [
    "DEFAULT_CLEARANCE_GAIN",
    "DEFAULT_INFLUENCE_M",
    "LinkClearance",
    "clearance_potential",
    "clearance_velocity",
    "obstacle_table",
    "signed_distance",
]

#: Default gain k of the clearance velocity, 1/(m s).
DEFAULT_CLEARANCE_GAIN = 20.0
#: Default influence distance d0, m: spheres farther than this from every obstacle add nothing.
DEFAULT_INFLUENCE_M = 0.1

#: Step of the time stencils of the clearance velocity's derivatives, s.
DEFAULT_STEP_S = 2e-3

#: Columns of an obstacle row: kind, centre (3), R row by row (9), half sizes (3).
KIND, CENTRE, ROT, HALF = 0, 1, 4, 13
OBSTACLE_COLUMNS = 16
SPHERE, BOX, CYLINDER = 0, 1, 2
#: Columns of a sphere row: chain row (the body's joint, root first), centre in that body's
#: frame (3), radius.
SPHERE_ROW, SPHERE_POINT, SPHERE_RADIUS = 0, 1, 4
SPHERE_COLUMNS = 5


def obstacle_table(obstacles) -> np.ndarray:
    """The real obstacles (``seds_drake.ds.obstacles.Obstacle``, world frame) as rows (N, 16).

    A sphere's half sizes are ``(radius, 0, 0)``, a box's its half edges, a
    cylinder's ``(radius, length / 2, 0)``.
    """
    rows = np.zeros((len(obstacles), OBSTACLE_COLUMNS))
    for i, o in enumerate(obstacles):
        if o.shape == "sphere":
            kind, half = SPHERE, (o.radius, 0.0, 0.0)
        elif o.shape == "box":
            kind, half = BOX, tuple(0.5 * np.asarray(o.size, dtype=float))
        elif o.shape == "cylinder":
            kind, half = CYLINDER, (o.radius, 0.5 * o.length, 0.0)
        else:
            raise ValueError(f"obstacle {o.name!r}: unknown shape {o.shape!r}")
        rows[i, KIND] = kind
        rows[i, CENTRE : CENTRE + 3] = o.center
        rows[i, ROT : ROT + 9] = np.asarray(o.rotation, dtype=float).reshape(9)
        rows[i, HALF : HALF + 3] = half
    return rows


@dataclass(frozen=True)
class LinkClearance:
    """The clearance task's geometry and gains (module docstring).

    Attributes
    ----------
    spheres : ndarray (S, 5)
        The links' covering spheres: chain row, centre in the body frame, radius.
    obstacles : ndarray (N, 16)
        :func:`obstacle_table` of the real obstacles, world frame.
    gain : float
        k, 1/(m s), > 0.
    influence_m : float
        d0, m, > 0.
    links : tuple of str
        The body name of each sphere (for reports).
    """

    spheres: np.ndarray
    obstacles: np.ndarray
    gain: float = DEFAULT_CLEARANCE_GAIN
    influence_m: float = DEFAULT_INFLUENCE_M
    links: tuple = ()
    step_s: float = DEFAULT_STEP_S

    def __post_init__(self) -> None:
        spheres = np.asarray(self.spheres, dtype=float)
        obstacles = np.asarray(self.obstacles, dtype=float)
        if spheres.ndim != 2 or spheres.shape[1] != SPHERE_COLUMNS or not np.all(
            np.isfinite(spheres)
        ):
            raise ValueError(f"link clearance: spheres must be finite rows of {SPHERE_COLUMNS}")
        if obstacles.ndim != 2 or obstacles.shape[1] != OBSTACLE_COLUMNS or not np.all(
            np.isfinite(obstacles)
        ):
            raise ValueError(
                f"link clearance: obstacles must be finite rows of {OBSTACLE_COLUMNS}"
            )
        object.__setattr__(self, "spheres", np.ascontiguousarray(spheres))
        object.__setattr__(self, "obstacles", np.ascontiguousarray(obstacles))
        object.__setattr__(self, "gain", as_positive(self.gain, "link_clearance gain"))
        object.__setattr__(
            self, "influence_m", as_positive(self.influence_m, "link_clearance influence_m")
        )


def signed_distance(row: np.ndarray, p: np.ndarray) -> tuple[float, np.ndarray]:
    """Signed distance from the point ``p`` (3,) to the obstacle ``row`` and its gradient in p.

    Outside the obstacle the gradient is the unit vector from the closest
    surface point to ``p``; inside, the outward normal of the nearest face
    (a box, a cylinder's side or caps) or the radial direction (a sphere).
    """
    c = row[CENTRE : CENTRE + 3]
    R = row[ROT : ROT + 9].reshape(3, 3)
    h = row[HALF : HALF + 3]
    kind = int(row[KIND])
    if kind == SPHERE:
        r = p - c
        dist = math.sqrt(float(r @ r))
        return dist - h[0], r / dist
    y = R.T @ (p - c)
    if kind == BOX:
        s = np.where(y < 0.0, -1.0, 1.0)
        q = np.abs(y) - h
        out = np.maximum(q, 0.0)
        norm = math.sqrt(float(out @ out))
        if norm > 0.0:
            return norm, R @ (s * out / norm)
        i = int(np.argmax(q))
        g = np.zeros(3)
        g[i] = s[i]
        return float(q[i]), R @ g
    rho = math.hypot(y[0], y[1])
    radial = np.array([y[0], y[1], 0.0]) / rho if rho > 0.0 else np.array([1.0, 0.0, 0.0])
    axial = np.array([0.0, 0.0, -1.0 if y[2] < 0.0 else 1.0])
    qr, qz = rho - h[0], abs(y[2]) - h[1]
    a, b = max(qr, 0.0), max(qz, 0.0)
    norm = math.hypot(a, b)
    if norm > 0.0:
        return norm, R @ ((a * radial + b * axial) / norm)
    return (qr, R @ radial) if qr >= qz else (qz, R @ axial)


def _distances(settings: LinkClearance, positions: np.ndarray):
    """(sphere, obstacle, d, gradient) for every pair."""
    for s, sphere in enumerate(settings.spheres):
        for o, row in enumerate(settings.obstacles):
            d, g = signed_distance(row, positions[s])
            yield s, o, d - sphere[SPHERE_RADIUS], g


def clearance_potential(settings: LinkClearance, positions: np.ndarray) -> float:
    """U of the module docstring at the sphere centres ``positions`` (S, 3), world frame."""
    d0, total = settings.influence_m, 0.0
    for _, _, d, _ in _distances(settings, np.asarray(positions, dtype=float)):
        if d < 0.0:
            total += d0 / 4.0 - d
        elif d < d0:
            total += d0 / 4.0 * (1.0 - d / d0) ** 4
    return settings.gain * total


def clearance_velocity(
    settings: LinkClearance, positions: np.ndarray, jacobians: np.ndarray
) -> np.ndarray:
    """q'_c = k sum phi(d) J_s^T n (n,), from the centres (S, 3) and their Jacobians (S, 3, n)."""
    positions = np.asarray(positions, dtype=float)
    jacobians = np.asarray(jacobians, dtype=float)
    d0 = settings.influence_m
    out = np.zeros(jacobians.shape[2])
    for s, _, d, g in _distances(settings, positions):
        if d < d0:
            out += settings.gain * (1.0 - max(d, 0.0) / d0) ** 3 * (jacobians[s].T @ g)
    return out
