# A grid site: a synthetic 2 km x 1.5 km elevation raster (config/site_grid.tif, made by
# benchmarks/make_site.py; invented heights, same licence as this repository) with a
# regulatory ceiling of 120 m above ground and three no-fly cylinders.
#
#   bash run.sh plan --config config/site_grid.yaml
#   ros2 run grkoa_planner planner --ros-args --params-file config/site_grid.yaml
#
# The GeoTIFF is in WGS 84 / UTM 33N; the planning frame is local: x, y in metres from the
# raster's lower-left corner, z in metres as in the raster. The file name is relative to
# this file. bounds.* are left out: they default to the raster's extent, from its lowest
# ground to its highest ground plus the ceiling.
/**/grkoa_planner:
  ros__parameters:
    frame_id: map
    terrain.source: grid
    terrain.grid.file: site_grid.tif
    terrain.grid.nodata: refuse          # refuse | fill (nearest valid cell)
    threats.x: [700.0, 1150.0, 1500.0]
    threats.y: [600.0, 900.0, 700.0]
    threats.radius: [120.0, 100.0, 90.0]
    uav.diameter: 1.0
    uav.safety_margin: 30.0
    uav.clearance: 10.0                  # above the surface model (trees included)
    uav.max_height_agl: 120.0            # every point of every segment
    start: [150.0, 150.0, 140.0]
    goal: [1850.0, 1350.0, 160.0]
    planner.algorithm: grkoa
    planner.population: 30
    planner.iterations: 50
    planner.waypoints: 0                 # 0: chosen from the route (docs/TERRAIN.md)
    planner.samples: 100
    planner.seed: -1
    planner.refine: true
    planner.seeding: corridors
