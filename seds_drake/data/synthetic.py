"""The built-in, offline demonstration set: synthetic kinesthetic reaching motions.

**These demonstrations are synthetic.** No robot or person recorded them. They
imitate the thesis's kinesthetic data set (5.1) so that the whole pipeline can
run, be tested and be benchmarked without external data:

- 17 demonstrations of the right hand (TCP) reaching one target, sampled at
  1 kHz, in metres, in the robot frame of the thesis (4.6.2): x forward,
  y left, z up, origin at the torso. The target sits front-right of the right
  shoulder, at :data:`TARGET`;
- the two characteristics of 5.1.2: every motion *approaches the target from
  the robot's right* (moving towards +y in its last centimetres), including
  those that start left of it, which swing around in front of the target; and
  every motion that *starts below the target first rises to the target
  height* at (almost) constant x and y, and only then approaches;
- a bell-shaped speed profile (minimum jerk along the path) with a peak of
  0.21-0.26 m/s, like the thesis's unscaled motions (5.3.1: at most
  0.25 m/s), framed by 0.3-0.6 s of rest before and after, so that the 0.1 m/s
  start and 0.01 m/s end thresholds of 5.1.3 cut something real;
- hand noise: Gaussian noise low-pass filtered at 5 Hz (band-limited, as
  physiological hand motion is), 0.5 mm RMS while moving at peak speed and
  0.1 mm at rest (noise grows with speed, as in human motor control);
- orientations: each demo slerps from its own start orientation (the grasp
  orientation turned by 20-45 degrees about a random axis) to the common grasp
  orientation :data:`GRASP_QUATERNION`, with the same progress profile as the
  position, plus 0.3 degree RMS band-limited noise.

How a demo is generated: start points are a fixed design of 17 offsets from
the target (right / left / below / above starts) jittered by up to 3 cm per
axis; via points encode the two characteristics (a rise point straight above
a low start; front via points for a left start; two approach points on the
target's right); a clamped cubic B-spline through those control points is the
path; the path is traversed by arc length with a minimum-jerk profile; noise
is added. Everything is drawn from ``numpy.random.default_rng(seed)``, so a
seed fixes the set. With the default pre-processing
(:func:`seds_drake.data.preprocess.preprocess`) the set gives about 5,500
training tuples, like the thesis's 5,492.
"""

from __future__ import annotations

import numpy as np

from seds_drake.core.validation import as_int
from seds_drake.data.demonstration import Demonstration

SAMPLE_RATE_HZ = 1000.0
"""Sampling rate of the synthetic recordings (thesis robot: 1 kHz)."""

TARGET = np.array([0.40, -0.30, 0.10])
"""Target (grasp) position in the robot frame, metres."""

SHOULDER = np.array([0.0, -0.25, 0.30])
"""Right shoulder in the robot frame, metres (for the workspace check in tests)."""

GRASP_QUATERNION = np.array([0.5, 0.5, 0.5, 0.5])
"""Common final orientation (w, x, y, z): hand z axis along +x (forward), hand x axis along +y."""

N_DEMOS = 17

# Start offsets from the target (metres): 5 right, 4 left, 5 below (2 of them
# also left), 3 above. The bottom-left region stays sparse, as in Fig. 5.3.
_START_OFFSETS = np.array([
    [-0.20, -0.30, 0.05], [-0.10, -0.35, -0.02], [-0.25, -0.20, 0.15],
    [0.00, -0.30, 0.10], [-0.30, -0.10, 0.00],
    [-0.15, 0.25, 0.05], [-0.05, 0.30, 0.00], [-0.25, 0.20, 0.12], [-0.10, 0.35, 0.15],
    [-0.20, -0.22, -0.22], [-0.10, -0.15, -0.20], [-0.25, 0.05, -0.22],
    [-0.05, -0.25, -0.22], [-0.15, 0.20, -0.20],
    [-0.30, -0.30, 0.25], [-0.18, 0.02, 0.20], [-0.20, 0.10, 0.25],
])  # fmt: skip

_JITTER = 0.03  # m, per axis
_LEFT_MARGIN = -0.05  # a start with y - y* above this must swing around to the right
_BELOW_MARGIN = -0.08  # a start with z - z* below this rises first
_PEAK_SPEED = (0.21, 0.26)  # m/s
_REST = (0.3, 0.6)  # s
_NOISE_CUTOFF_HZ = 5.0
_NOISE_RMS_MOVING = 0.5e-3  # m, at peak speed
_NOISE_RMS_REST = 0.1e-3  # m
_ORI_NOISE_RMS = np.deg2rad(0.3)
_START_TILT = np.deg2rad((20.0, 45.0))


def start_class(offset: np.ndarray) -> tuple[bool, bool]:
    """(starts left of the target, starts below it) for a start offset x0 - x*, (3,) m."""
    return bool(offset[1] > _LEFT_MARGIN), bool(offset[2] < _BELOW_MARGIN)


def _control_points(start: np.ndarray) -> np.ndarray:
    """Control points (P, 3) of the path from ``start`` to :data:`TARGET`."""
    tx, ty, tz = TARGET
    points = [start]
    left, below = start_class(start - TARGET)
    current = start
    if below:
        # Rise at constant x, y: the doubled control point pins the corner.
        rise = np.array([start[0], start[1], tz])
        points += [start + np.array([0.0, 0.0, 0.5 * (tz - start[2])]), rise, rise]
        current = rise
    if left:
        # Swing around in front of the target (between it and the robot).
        z_mid = tz + 0.5 * (current[2] - tz)
        points += [np.array([tx - 0.17, ty + 0.03, z_mid]), np.array([tx - 0.11, ty - 0.15, tz])]
    # Two approach points on the target's right fix the final direction (+y).
    points += [TARGET + np.array([-0.04, -0.12, 0.0]), TARGET + np.array([-0.01, -0.05, 0.0])]
    points.append(TARGET)
    return np.array(points)


def _clamped_cubic_bspline(control: np.ndarray, n_eval: int) -> np.ndarray:
    """Evaluate a clamped cubic B-spline with ``control`` (P, 3) at n_eval parameters."""
    from scipy.interpolate import BSpline

    n_ctrl = len(control)
    degree = min(3, n_ctrl - 1)
    inner = np.linspace(0.0, 1.0, n_ctrl - degree + 1)
    knots = np.concatenate([np.zeros(degree), inner, np.ones(degree)])
    return BSpline(knots, control, degree)(np.linspace(0.0, 1.0, n_eval))


def _minimum_jerk(tau: np.ndarray) -> np.ndarray:
    """Normalised minimum-jerk progress s(tau) in [0, 1] for tau in [0, 1] (clipped)."""
    tau = np.clip(tau, 0.0, 1.0)
    return np.clip(tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2), 0.0, 1.0)


def _band_limited_noise(rng: np.random.Generator, n: int, dim: int, fs: float) -> np.ndarray:
    """Zero-phase low-passed white noise (n, dim) with unit RMS per column."""
    from scipy.signal import butter, sosfiltfilt

    sos = butter(2, _NOISE_CUTOFF_HZ, fs=fs, output="sos")
    noise = sosfiltfilt(sos, rng.standard_normal((n + 2000, dim)), axis=0)[1000:-1000]
    return noise / np.sqrt(np.mean(noise**2, axis=0))


def _scalar_first(q_xyzw: np.ndarray) -> np.ndarray:
    return np.concatenate([q_xyzw[:, 3:], q_xyzw[:, :3]], axis=1)


def _one_demo(rng: np.random.Generator, index: int) -> Demonstration:
    from scipy.spatial.transform import Rotation, Slerp

    fs = SAMPLE_RATE_HZ
    start = TARGET + _START_OFFSETS[index] + rng.uniform(-_JITTER, _JITTER, 3)
    path = _clamped_cubic_bspline(_control_points(start), 20_000)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    length = arc[-1]

    peak = rng.uniform(*_PEAK_SPEED)
    duration = 1.875 * length / peak  # minimum jerk: peak speed = 1.875 L / T
    rest_before, rest_after = rng.uniform(*_REST, size=2)
    n = int(np.ceil((rest_before + duration + rest_after) * fs)) + 1
    t = np.arange(n) / fs
    progress = _minimum_jerk((t - rest_before) / duration)
    x_clean = np.column_stack([np.interp(progress * length, arc, path[:, k]) for k in range(3)])

    speed = np.linalg.norm(np.gradient(x_clean, t, axis=0), axis=1)
    rms = _NOISE_RMS_REST + (_NOISE_RMS_MOVING - _NOISE_RMS_REST) * speed / peak
    x = x_clean + rms[:, None] * _band_limited_noise(rng, n, 3, fs)

    grasp = Rotation.from_quat(np.roll(GRASP_QUATERNION, -1))
    axis = rng.standard_normal(3)
    tilt = rng.uniform(*_START_TILT) * axis / np.linalg.norm(axis)
    ends = Rotation.concatenate([Rotation.from_rotvec(tilt) * grasp, grasp])
    rot = Slerp([0.0, 1.0], ends)(progress)
    wobble = Rotation.from_rotvec(_ORI_NOISE_RMS * _band_limited_noise(rng, n, 3, fs))
    q = _scalar_first((wobble * rot).as_quat())
    q *= np.where(q[:, :1] < 0.0, -1.0, 1.0)  # w >= 0; the motion stays far from 180 degrees

    return Demonstration(t=t, x=x, x_dot=np.gradient(x, t, axis=0), q=q, name=f"synthetic #{index}")


def synthetic_reaching(seed: int = 0) -> list[Demonstration]:
    """The built-in synthetic set of 17 reaching demonstrations (see the module docstring).

    Parameters
    ----------
    seed : int
        Seed of ``numpy.random.default_rng``; equal seeds give identical sets.

    Returns
    -------
    list of 17 Demonstration
        Each with ``t`` (T,) s at 1 kHz, ``x`` (T, 3) m in the robot frame
        (x forward, y left, z up), ``x_dot`` (T, 3) m/s (central differences of
        the noisy positions) and ``q`` (T, 4) scalar-first unit quaternions.
        T is about 3,000-7,000. All end (up to hand noise) at :data:`TARGET`.
    """
    rng = np.random.default_rng(as_int(seed, "seed"))
    return [_one_demo(rng, i) for i in range(N_DEMOS)]
