# A mountain biker at 5.5 m/s on a winding forest track (254 m, ten bends), who stops at the
# end of the track and stands; filmed from the right with a low camera (15 deg tilt, 10 m; at 12 deg and 9 m the drone flies
# at 2.6 m and the stopping guard held it at its start for the whole run, docs/vision.md).
# Different trees, seed, speed, shot side and tilt from forest_biker.yaml: the check that the
# vision chain is not tuned to that one scenario (docs/vision.md). 46 s riding, then 24 s standing.
duration: 70             # s
world:
  size: [250, 250, 100]  # m
  origin: [-125, -125, 0]
  seed: 23
  random_trees: {count: 220, region: [-110, -110, 110, 110], trunk_radius: [0.15, 0.35],
                 height: [6, 16], canopy_radius: [1.0, 3.0], clearance: 3}
actor:
  kind: bicycle
  speed: 5.5             # m/s
  path: [[-60, -40], [-40, -25], [-30, -5], [-40, 15], [-25, 35], [0, 40], [15, 25], [10, 5],
         [25, -15], [45, -20], [60, -5], [55, 20]]
  at_end: stop
drone:
  start: [-54.1, -47.8, 3.3]
  max_speed: 12
  max_acceleration: 6
shot: {type: right, distance: 10, tilt_deg: 15}
sensors:
  lidar: {rate_hz: 10, beams: 16, fov_deg: [-15, 15], azimuth_step_deg: 0.2,
          max_range: 100, noise_m: 0.02}
  camera: {rate_hz: 15, width: 960, height: 540, hfov_deg: 80}
