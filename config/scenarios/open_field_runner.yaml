# A runner at 3.5 m/s on a rounded-rectangle loop (~330 m) in an open field with two sheds far
# away: the baseline without occlusion or obstacle avoidance. Filmed from the right.
duration: 100            # s (~1 lap)
world:
  size: [250, 250, 100]  # m
  origin: [-125, -125, 0]
  seed: 3
  obstacles:
    - {type: box, min: [90, 60, 0], max: [100, 75, 5]}
    - {type: box, min: [-110, -90, 0], max: [-95, -80, 4]}
actor:
  kind: person
  speed: 3.5             # m/s
  path: [[-50, -30], [40, -30], [55, -20], [60, 0], [55, 20], [40, 30], [-50, 30], [-65, 20],
         [-70, 0], [-65, -20]]
  at_end: loop
drone:
  start: [-50, -38.5, 3.7]
  max_speed: 12
  max_acceleration: 6
shot: {type: right, distance: 8, tilt_deg: 20}
sensors:
  lidar: {rate_hz: 10, beams: 16, fov_deg: [-15, 15], azimuth_step_deg: 0.2,
          max_range: 100, noise_m: 0.02}
  camera: {rate_hz: 15, width: 960, height: 540, hfov_deg: 80}
