"""The project's constants in one place: gains, rates and robot parameters, with units.

Values marked *thesis* are taken from the specification (thesis equation
or section in brackets); the others are our choices, documented where they
are set.  Robot dimensions and inertias are approximations of a human-size
arm (no public neoDavid model exists).
"""

from __future__ import annotations

import numpy as np

# --- Motion generation -------------------------------------------------------

#: Scale factor of the motion generator in the fast experiments (thesis 5.3.2).
FAST_SCALE = 5.0

#: Euler step of the thesis's rollouts, seconds (thesis 4.6).
ROLLOUT_DT = 1e-3

#: Eigenvalue bounds on position covariances, m^2 (thesis 4.6.1: alpha = 1e-3, beta = 100 alpha).
EIGENVALUE_LOWER_M2 = 1e-3
EIGENVALUE_UPPER_M2 = 100 * EIGENVALUE_LOWER_M2

# --- Reference mapping -------------------------------------------------------

#: Damping of the damped-least-squares pseudo-inverse J^T (J J^T + eps I)^-1 (thesis 5.2.1, footnote).
DLS_EPSILON = 1e-4

#: Ramp-up rates rho of psi(t) = min(1, rho t), 1/s, for velocity, acceleration, jerk
#: (thesis (5.10): 6, 20, 50) and snap (ours: continues the roughly x2.5 progression).
RAMP_UP_RATES = (6.0, 20.0, 50.0, 125.0)

#: Null-space PD gains for the 5-DoF arm (thesis (5.7)-(5.9)): stiffness 1/s, damping (dimensionless).
NULL_SPACE_STIFFNESS_5DOF = np.array([5.0, 5.0, 5.0, 5.0, 2.0])
NULL_SPACE_DAMPING_5DOF = np.array([1.0, 1.0, 1.0, 1.0, 0.1])
NULL_SPACE_NOMINAL_5DOF_RAD = np.deg2rad([0.0, 30.0, 0.0, 30.0, 0.0])

#: The same generalised to the 7-DoF arm: the wrist joints 6-7 get the weak-joint gains
#: of joint 5 and a neutral nominal angle.
NULL_SPACE_STIFFNESS_7DOF = np.array([5.0, 5.0, 5.0, 5.0, 2.0, 2.0, 2.0])
NULL_SPACE_DAMPING_7DOF = np.array([1.0, 1.0, 1.0, 1.0, 0.1, 0.1, 0.1])
NULL_SPACE_NOMINAL_7DOF_RAD = np.deg2rad([0.0, 30.0, 0.0, 30.0, 0.0, 0.0, 0.0])

# --- Robot and controller ----------------------------------------------------
# (arm dimensions, motor inertias, spring parameters and ESP gains follow below)
