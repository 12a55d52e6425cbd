# A grid site from a bare .npy array (config/site_grid.npy, made by benchmarks/make_site.py:
# 600 m x 400 m at 5 m cells, invented heights, same licence as this repository). A .npy
# has no geo-metadata: terrain.grid.resolution and terrain.grid.origin place it, the row
# index being y and the column index x.
#
#   bash run.sh plan --config config/site_grid_npy.yaml
/**/grkoa_planner:
  ros__parameters:
    frame_id: map
    terrain.source: grid
    terrain.grid.file: site_grid.npy
    terrain.grid.resolution: [5.0, 5.0]    # dx, dy in metres
    terrain.grid.origin: [2.5, 2.5]        # x, y of the centre of cell [0, 0]
    terrain.grid.offset: 0.0               # added to every height (a datum change)
    threats.x: [300.0]
    threats.y: [200.0]
    threats.radius: [40.0]
    uav.diameter: 1.0
    uav.safety_margin: 15.0
    uav.clearance: 5.0
    uav.max_height_agl: 60.0
    start: [40.0, 40.0, 60.0]
    goal: [560.0, 360.0, 50.0]
    planner.algorithm: grkoa
    planner.population: 30
    planner.iterations: 50
    planner.waypoints: 5
    planner.samples: 100
    planner.seed: -1
