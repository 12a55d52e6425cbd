# The paper's simple forest (GRKOA paper, Tables 2-3): five hills and no threats in a
# 100 x 100 x 250 space. The straight line from start to goal is clear, so good runs end
# just above 152.63, the straight-line distance.
#
# A standard ROS 2 parameters file (see complex_forest.yaml). There are no threat cylinders:
# the threats.* keys are left out, which means no threats (ROS cannot type an empty list).
/**/grkoa_planner:    # any namespace: a fleet of UAVs shares one file
  ros__parameters:
    frame_id: map
    bounds.min: [0.0, 0.0, 0.0]
    bounds.max: [100.0, 100.0, 250.0]
    terrain.hills.x: [30.0, 60.0, 55.0, 80.0, 25.0]
    terrain.hills.y: [60.0, 25.0, 55.0, 70.0, 25.0]
    terrain.hills.height: [60.0, 70.0, 75.0, 70.0, 40.0]
    terrain.hills.spread_x: [12.0, 10.0, 9.0, 10.0, 8.0]
    terrain.hills.spread_y: [12.0, 14.0, 9.0, 10.0, 8.0]
    uav.diameter: 1.0
    uav.safety_margin: 5.0      # S: same as the complex forest (no threats use it here)
    uav.clearance: 2.0          # see complex_forest.yaml
    uav.max_speed: 5.0          # the timed trajectory's limits, as in complex_forest.yaml
    uav.max_acceleration: 2.0
    start: [10.0, 10.0, 50.0]
    goal: [94.0, 89.0, 150.0]
    planner.algorithm: grkoa
    planner.population: 30
    planner.iterations: 50
    planner.waypoints: 5        # same as the complex forest, so the two are comparable
    planner.samples: 100
    planner.seed: -1
    planner.refine: true          # the pipeline; false + seeding random: the paper's
    planner.seeding: corridors
