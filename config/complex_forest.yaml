# The paper's complex forest (GRKOA paper, Tables 2-3): twelve hills and four threat
# cylinders in a 100 x 100 x 250 space. The straight line from start to goal cuts through
# the terrain, so every planner must climb over or weave between the hills.
#
# This is a standard ROS 2 parameters file: the node takes it with
#   ros2 run grkoa_planner planner --ros-args --params-file config/complex_forest.yaml
# and Scenario.from_yaml / grkoa-plan / grkoa-experiment read the same file.
# Write doubles as 1.0, not 1: ROS types 1 as an integer and rejects it for a double.
/**/grkoa_planner:    # any namespace: a fleet of UAVs shares one file
  ros__parameters:
    frame_id: map
    bounds.min: [0.0, 0.0, 0.0]
    bounds.max: [100.0, 100.0, 250.0]
    # z(x, y) = sum h exp(-((x - x0)/sx)^2 - ((y - y0)/sy)^2), one entry per hill
    terrain.hills.x: [20.0, 35.0, 38.0, 52.0, 50.0, 65.0, 70.0, 85.0, 80.0, 30.0, 60.0, 15.0]
    terrain.hills.y: [35.0, 20.0, 40.0, 52.0, 70.0, 40.0, 62.0, 75.0, 45.0, 75.0, 85.0, 60.0]
    terrain.hills.height: [90.0, 80.0, 110.0, 125.0, 95.0, 120.0, 140.0, 150.0, 110.0, 100.0,
                           120.0, 70.0]
    terrain.hills.spread_x: [9.0, 10.0, 8.0, 9.0, 10.0, 9.0, 9.0, 8.0, 10.0, 10.0, 9.0, 8.0]
    terrain.hills.spread_y: [10.0, 8.0, 8.0, 9.0, 9.0, 10.0, 8.0, 9.0, 9.0, 10.0, 9.0, 8.0]
    # Vertical threat cylinders (x, y, radius), of unbounded height.
    threats.x: [45.0, 58.0, 75.0, 30.0]
    threats.y: [30.0, 62.0, 80.0, 45.0]
    threats.radius: [6.0, 5.0, 5.0, 5.0]
    uav.diameter: 1.0           # D, the paper's value
    # S = 5: the paper leaves S open and Phung's 10 D is a tenth of this 100-unit map; a
    # 5-unit band still repels paths from the cylinders without closing the gaps between
    # them (the narrowest gap, threats 1 and 3 at (58,62) and (30,45), is far wider).
    uav.safety_margin: 5.0
    # 2 units of clearance above the canopy model: twice the UAV diameter, small against
    # the 70-150 unit hills, so it changes which valleys are open only where a path grazes.
    uav.clearance: 2.0
    # Limits of the timed trajectory (~/trajectory, the stamps of planned_path): |v| and
    # |a| (along and across the path) in units per second and per second squared.
    uav.max_speed: 5.0
    uav.max_acceleration: 2.0
    start: [10.0, 10.0, 50.0]
    goal: [94.0, 89.0, 150.0]
    planner.algorithm: grkoa
    planner.population: 30
    planner.iterations: 50
    # 5 waypoints: 15 decision variables. Fewer (3) cannot bend the spline round two hills
    # in a row; more (8+) makes the 30 x 50 budget too thin for the paper's algorithms.
    planner.waypoints: 5
    # 100 samples: segments of ~1.7 units on a ~170-unit path, fine against hill spreads
    # of 8-10 units; the cost proves every segment clear of the terrain from its ends with
    # a bound on the terrain's curvature (splitting the segments it cannot prove), and the
    # final verdict checks every segment the same way (docs/ALGORITHMS.md §5.4).
    planner.samples: 100
    planner.seed: -1            # -1: a fresh seed per plan; >= 0 for repeatable plans
    # The planning pipeline (the default): corridor seeding + the optimiser + a gradient
    # refinement. refine: false with seeding: random is the paper's algorithm alone.
    planner.refine: true
    planner.seeding: corridors
