# Scenarios with obstacles (docs/design/obstacles.md), for --scenario-file:
#   seds-drake scenario --scenario-file diagrams/obstacle_scenarios.yaml --scenario-name shelf
#   seds-drake random-starts --scenario-file diagrams/obstacle_scenarios.yaml --scenario-name shelf ...
# Like any scenario file of your own, wherever it lies, each entry is layered over the _defaults of
# the packaged scenarios.yaml beside this file (seds-drake scenario; random-starts over its own
# defaults, see its --help); a _defaults block in your own file is not read. docs/guide.md lists
# every field.
#
# Obstacles: robot frame, m; each is grown by the TCP's radius
# (4.5 cm) plus obstacle_margin_m for the modulation, and the runs measure the TCP's and
# the links' clearance.  The shelf's boards are 38 cm apart, so that their grown covers
# (13.9 cm above and below each board's centre with the shelf's 5 cm margin) leave the
# target's compartment open; the margin is above the default (docs/design/obstacles.md: it absorbs
# the tracked TCP's overshoot, and a TCP that overshoots into it is pushed back out).
_obstacles:
  shelf: &shelf
    - {name: shelf_bottom, shape: box, center: [0.47, -0.30, -0.08], size: [0.34, 0.60, 0.02]}
    - {name: shelf_top, shape: box, center: [0.47, -0.30, 0.30], size: [0.34, 0.60, 0.02]}
  table: &table
    - {name: table_top, shape: box, center: [0.62, -0.30, -0.07], size: [0.50, 0.90, 0.04]}
  sphere_between: &sphere_between
    # halfway between the default start (target + start_offset) and the target
    - {name: ball, shape: sphere, center: [0.30, -0.45, 0.125], radius: 0.05}

shelf:
  description: Into a shelf's compartment from in front of it, two boards as obstacles, scale 2
  config: {scale: 2.0, reference_orders: 3, obstacles: *shelf, obstacle_margin_m: 0.05}
  # (random-starts --scenario-name shelf runs this long; the slowest starts at scale 2 need it)
  duration: 6.0
  start_offset: [-0.25, 0.0, 0.0]

shelf_below:
  description: Into the shelf's compartment from below its bottom board, scale 2
  config: {scale: 2.0, reference_orders: 3, obstacles: *shelf, obstacle_margin_m: 0.05}
  duration: 4.0
  start_offset: [-0.25, -0.10, -0.28]

shelf_above:
  description: Into the shelf's compartment from above its top board, scale 2
  config: {scale: 2.0, reference_orders: 3, obstacles: *shelf, obstacle_margin_m: 0.05}
  duration: 4.0
  start_offset: [-0.25, -0.10, 0.32]

table:
  description: A reach over a table's edge from below the table top, scale 2
  config: {scale: 2.0, reference_orders: 3, obstacles: *table, obstacle_margin_m: 0.03}
  duration: 4.0
  start_offset: [-0.25, -0.15, -0.22]

sphere_between:
  description: One sphere between the default start and the target, scale 2
  config: {scale: 2.0, reference_orders: 3, obstacles: *sphere_between,
           obstacle_margin_m: 0.03}
  duration: 4.0

sphere_between_7dof:
  description: The 7-DoF arm past a 6 cm sphere between the default start and the target, scale 2
  # its forearm touches the ball unless link_clearance is on (docs/design/link-clearance.md)
  config: {n_dof: 7, scale: 2.0, reference_orders: 3, obstacle_margin_m: 0.03,
           obstacles: [{name: ball, shape: sphere, center: [0.30, -0.45, 0.125], radius: 0.06}]}
  duration: 4.0
