"""The project's constants in one place: gains, rates and robot parameters, with units.

Values marked *thesis* are taken from the specification (thesis equation
or section in brackets); the others are our choices, documented where they
are set.  Robot dimensions and inertias are approximations of a human-size
arm (no public neoDavid model exists).
"""

from __future__ import annotations

import numpy as np

# --- Motion generation -------------------------------------------------------

#: The names of the time-derivative orders 1 to 4 of a reference, as ports and fields use them.
ORDER_NAMES = ("velocity", "acceleration", "jerk", "snap")

#: Euler step of the thesis's rollouts, seconds (thesis 4.6).
ROLLOUT_DT = 1e-3

#: Ratio of the upper to the lower eigenvalue bound on position covariances (thesis 4.6.1:
#: beta = 100 alpha); training.bounds.EigenvalueBounds builds the bounds from it.
BETA_OVER_ALPHA = 100.0

#: Eigenvalue bounds on position covariances, m^2 (thesis 4.6.1: alpha = 1e-3).
EIGENVALUE_LOWER_M2 = 1e-3
EIGENVALUE_UPPER_M2 = BETA_OVER_ALPHA * EIGENVALUE_LOWER_M2

# --- Reference mapping -------------------------------------------------------

#: Damping of the damped-least-squares pseudo-inverse J^T (J J^T + eps I)^-1
#: (thesis 5.2.1, footnote).
DLS_EPSILON = 1e-4

#: Ramp-up rates rho of psi(t) = min(1, rho t), 1/s, for velocity, acceleration, jerk
#: (thesis (5.10): 6, 20, 50) and snap (ours: continues the roughly x2.5 progression).
RAMP_UP_RATES = (6.0, 20.0, 50.0, 125.0)

#: Null-space PD gains for the 5-DoF arm (thesis (5.7)-(5.9)): stiffness 1/s,
#: damping (dimensionless).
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

# Elastic-joint arm (models/urdf/arm7.urdf; link masses and inertias live there).
# No public neoDavid numbers exist: these are our choices for a human-size arm,
# per joint 1..7 (the 5-DoF arm uses the first five entries).

#: Reflected motor inertia B, kg m^2 (a ~1e-5 kg m^2 rotor behind a 1:100 gear
#: for the FSJ joints 1-4; smaller drives in the forearm/wrist).
MOTOR_INERTIA_KGM2 = np.array([0.10, 0.10, 0.06, 0.06, 0.01, 0.01, 0.01])

#: Spring stiffness at zero deflection k0, Nm/rad: FSJ-like 200 for joints 1-4
#: (thesis 2.1: 200-800 Nm/rad), softer for the forearm/wrist.
SPRING_STIFFNESS_NM_PER_RAD = np.array([200.0, 200.0, 200.0, 200.0, 40.0, 40.0, 40.0])

#: Progression a of psi = (k0/a) sinh(a phi), 1/rad: kappa = k0 cosh(a phi)
#: rises 200 -> ~800 Nm/rad over +-0.25 rad for a = 8 (docs/design/esp.md).
SPRING_PROGRESSION_PER_RAD = np.array([8.0, 8.0, 8.0, 8.0, 8.0, 8.0, 8.0])

#: Damping ratio zeta of every link mode on its springs (2.10a): the ESP
#: controller's default link-side damping is D(q) = 2 zeta (M(q) # K)
#: (seds_drake.control.esp.ModalDamping), configuration dependent.
ESP_LINK_DAMPING_RATIO = 0.7

#: A constant diagonal alternative, Nm s/rad: D_i = 2 zeta sqrt(k0_i M_ii) with
#: zeta = 0.7 and M_ii the link inertia at the null-space nominal pose
#: ([0.374, 0.467, 0.025, 0.088, 0.0008, 0.0019, 0.0020] kg m^2 from the URDF),
#: i.e. a damping ratio 0.7 of each link swinging alone on its spring.  Away
#: from that pose it can damp a light mode far faster than a 1 kHz controller
#: can follow (seds_drake.control.esp, "Link damping D").
ESP_LINK_DAMPING_NMS_PER_RAD = np.array([12.1, 13.5, 3.1, 5.9, 0.25, 0.38, 0.39])

#: Motor-side PD on eta (2.9): K_P, Nm/rad, and K_D = 2 zeta_m sqrt((K_P + k0) B),
#: Nm s/rad, with zeta_m = 0.7, which damps the motor coordinate eta against
#: spring plus K_P (2.10b) at 40-110 rad/s, well above the link modes.
ESP_KP_NM_PER_RAD = np.array([400.0, 400.0, 400.0, 400.0, 80.0, 80.0, 80.0])
ESP_KD_NMS_PER_RAD = np.array([10.8, 10.8, 8.4, 8.4, 1.53, 1.53, 1.53])

#: Motor-side friction defaults (used when friction is switched on): viscous,
#: Nm s/rad, and Coulomb, Nm (smoothed with tanh over 0.01 rad/s).
MOTOR_VISCOUS_FRICTION_NMS_PER_RAD = np.array([0.2, 0.2, 0.2, 0.2, 0.02, 0.02, 0.02])
MOTOR_COULOMB_FRICTION_NM = np.array([0.5, 0.5, 0.5, 0.5, 0.05, 0.05, 0.05])
MOTOR_COULOMB_SMOOTHING_RAD_PER_S = 0.01

#: Unmodelled link-side joint friction (off unless a scenario asks for it; the
#: controller never knows it): viscous, Nm s/rad, and Coulomb, Nm, per joint,
#: smoothed with tanh over LINK_COULOMB_SMOOTHING_RAD_PER_S. Light joints get
#: proportionally less so the smoothed friction does not make the links stiff.
LINK_VISCOUS_FRICTION_NMS_PER_RAD = np.array([0.5, 0.5, 0.3, 0.3, 0.02, 0.02, 0.02])
LINK_COULOMB_FRICTION_NM = np.array([1.0, 1.0, 0.5, 0.5, 0.02, 0.02, 0.02])
LINK_COULOMB_SMOOTHING_RAD_PER_S = 0.05

#: Mechanical joint stops at the URDF limits (systems/joint_stops.py): stiffness,
#: Nm/rad (5x the joint spring, so a stop holds against the springs), and the
#: Hunt-Crossley damping per radian of penetration, Nm s/rad^2 (k x 1 s).
JOINT_STOP_STIFFNESS_NM_PER_RAD = np.array([1000.0, 1000.0, 1000.0, 1000.0, 200.0, 200.0, 200.0])
JOINT_STOP_DAMPING_NMS_PER_RAD2 = JOINT_STOP_STIFFNESS_NM_PER_RAD * 1.0

#: Joint-limit weighting of the reference mapper's null-space projector
#: (seds_drake.control.reference_mapping.joint_limit_weights): a joint's weight falls
#: from 1 to the floor over the last buffer before a limit, so that the other joints'
#: null-space motion is not mixed into it there (ReachingConfig.joint_limit_weight_floor
#: sets another floor).
JOINT_LIMIT_BUFFER_RAD = 0.2
JOINT_LIMIT_WEIGHT_FLOOR = 0.01
