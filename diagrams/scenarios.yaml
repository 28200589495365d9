# The thesis's closed-loop experiments (chapter 5.3), one entry per scenario, keyed by name.
#
# Read by seds_drake.diagrams.scenarios.load_scenarios with pydrake's
# yaml_load_typed: each entry is a Scenario.
#   description, config, duration (s)   required
#   config            ReachingConfig fields that differ from their defaults;
#                     config.simulator is a Drake SimulatorConfig
#   start_offset      initial hand position relative to the target, robot frame, m
#   target            target in the robot frame, m
#   target_orientation  (w, x, y, z) in the robot frame; null: the hand's
#                     orientation at the target in the nominal posture
#   start_tilt_deg    start orientation turned this far from the target's
#   events            {time: s, kind: target, value: offset from the target, m}
#                     {time: s, kind: wrench, value: [torque; force] at the hand, world, N m / N}
#   thesis            the thesis's numbers, for reports
#
# Root keys starting with "_" are not scenarios: they hold the anchors used below,
# and _defaults, the first layer of a scenario of your own (seds-drake scenario
# --scenario-file FILE --scenario-name NAME, --scenario-text YAML, --target X Y Z):
# a file's entry gives only what differs from these (docs/guide.md lists every field).

_defaults:
  description: a scenario of your own
  config: {scale: 2.0, reference_orders: 3}
  duration: 4.0

_scales:
  fast: &fast 5.0          # the fast reaches (5.3.2, 5.3.3, 5.3.6)
  moderate: &moderate 2.0  # target moves, pushes, the 7-DoF pose task (5.3.5)

unscaled:
  description: Unscaled motion generator with all references (5.3.1)
  config: {scale: 1.0, reference_orders: 3}
  duration: 6.0
  thesis: {peak_tcp_speed_m_s: 0.25, acc_and_jerk_refs: below 1}

fast_velocity_only:
  description: Scale 5, velocity reference only (5.3.2)
  config: {scale: *fast, reference_orders: 1}
  duration: 2.5
  thesis: {overshoot_x_y_m: 0.10, peak_tcp_speed_m_s: 1.43}

fast_all:
  description: Scale 5, velocity, acceleration and jerk references (5.3.3)
  config: {scale: *fast, reference_orders: 3}
  duration: 2.5
  thesis: {overshoot_x_y_m: 0.0, peak_tcp_speed_m_s: 1.63}

fast_snap:
  description: Scale 5, references up to snap (our extension)
  config: {scale: *fast, reference_orders: 4}
  duration: 2.5

perturb_x:
  description: Target moved 10 cm along x during the motion, scale 2 (5.3.5)
  config: {scale: *moderate, reference_orders: 3}
  duration: 4.0
  events:
    - {time: 0.3, kind: target, value: [0.10, 0.0, 0.0]}

perturb_y:
  description: Target moved 10 cm along y during the motion, scale 2 (5.3.5)
  config: {scale: *moderate, reference_orders: 3}
  duration: 4.0
  events:
    - {time: 0.3, kind: target, value: [0.0, 0.10, 0.0]}

perturb_z:
  description: Target moved 10 cm along z during the motion, scale 2 (5.3.5)
  config: {scale: *moderate, reference_orders: 3}
  duration: 4.0
  events:
    - {time: 0.3, kind: target, value: [0.0, 0.0, 0.10]}

push:
  description: A 20 N, 0.1 s push on the hand along x after reaching, scale 2 (5.3.5)
  config: {scale: *moderate, reference_orders: 3}
  duration: 4.0
  events:
    - {time: 1.5, kind: wrench, value: [0.0, 0.0, 0.0, 20.0, 0.0, 0.0]}
    - {time: 1.6, kind: wrench, value: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]}

pose_7dof:
  description: 7-DoF arm reaching position and grasp orientation (SEDS + QuatDS), scale 2
  config: {n_dof: 7, scale: *moderate, reference_orders: 3, orientation: true}
  duration: 4.0
  # The synthetic grasp needs the wrist far beyond its limits on this arm;
  # the target is the hand's orientation at the target in the nominal posture.
  target_orientation: null

reach_and_grasp:
  description: Fast reach with a distance-dependent finger-closure signal, scale 5 (5.3.6)
  config: {scale: *fast, reference_orders: 3}
  duration: 2.5
  thesis: {reach_and_grasp_time_s: 1.16}
