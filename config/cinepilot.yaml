# cinepilot configuration: every tunable, with its unit and the default the program uses when
# a key (or the whole file) is absent. Load with `cinepilot --config config/cinepilot.yaml`.
# Unknown keys and out-of-range values are errors that name the key. Angles in *_deg keys are
# converted to radians on load; everything else is SI (m, s, rad, Hz).

mapping:
  grid:
    origin: [-125.0, -125.0, -10.0]  # [m] world position of the grid's min corner
    resolution: 1.0                  # [m] voxel edge
    size: [250, 250, 100]            # voxels along x, y, z
  l_free: 20                # subtracted along each ray (before its endpoint), saturating at 0
  l_occ: 60                 # added at a hit's endpoint, saturating at 255
  free_threshold: 107       # value <= 107: Free
  occupied_threshold: 147   # value >= 147: Occupied; in between (incl. the initial 127): Unknown
  hit_priority_in_scan: true  # a hit voxel is not lowered by its own scan's rays (thin obstacles)
  truncation_m: 5.0         # [m] signed distance truncation
  prefault: auto            # auto | on | off: commit the grid, distance map and snapshot buffers
                            # at start-up (no page faults in flight, flat RSS; docs/mapping.md)
  prefault_limit_mib: 512   # [MiB] auto prefaults when they total at most this (1 m: 136.5 MiB)
  lidar_mount:              # T_B_L: LiDAR in the body frame (FLU)
    xyz: [0.0, 0.0, -0.15]  # [m]
    rpy_deg: [0.0, 0.0, 0.0]  # roll, pitch, yaw [deg]; R = Rz(yaw) Ry(pitch) Rx(roll)

planner:
  n: 100                        # waypoints (horizon = n * dt = 10 s)
  dt: 0.1                       # [s] waypoint spacing
  alpha: [1.0, 1.0, 1.0]        # smoothness weights for velocity, acceleration, jerk
  lambda_shot: 1.0              # shot-quality weight
  lambda_obstacle: 50.0         # obstacle weight
  lambda_occlusion: 2.0         # occlusion weight
  epsilon_obstacle_m: 2.0       # [m] clearance below which the obstacle cost starts
  # obstacle_inflation_m: derived when absent: runtime.drone_radius_m + half the diagonal of a
  #   mapping.grid voxel (1.216 m at 1 m, 0.783 m at 0.5 m; docs/design-notes.md). Set it here
  #   to override.
  epsilon_occlusion_m: 1.0      # [m] epsilon of the occlusion cost
  obstacle_samples_per_segment: 2
  obstacle_sample_spacing_m: 0.0    # [m] ... and long segments sampled at least this densely (0 = off)
  occlusion_samples: 16         # quadrature points per line of sight
  actor_clearance_m: 1.0        # [m] line of sight next to the actor that is ignored
  actor_height_offset_m: 0.0    # [m] added to the forecast z (the forecast is the centre already)
  eta: 1.0                      # step scale (1 = Newton step on the quadratic terms)
  max_iterations: 50
  relative_tolerance: 0.001
  max_backtracks: 8
  max_warm_start_age_s: 2.0     # [s]
  restart_from_quadratic_optimum: true
  restart_probe_iterations: 3
  max_speed_mps: 12.0           # [m/s] the vehicle's speed limit: faster segments pay the speed cost
  lambda_speed: 10.0            # speed-limit weight (0 = off)
  actor_standoff_m: 4.0         # [m] horizontal stand-off from the actor (<= half the shot's distance)
  lambda_standoff: 100.0        # stand-off weight (0 = off)
  obstacle_escalations: 2       # descents with l2 x factor after an uncertified result (0 = off)
  obstacle_escalation_factor: 10.0
  escalate_below_clearance_m: 0.0   # [m] escalate certified plans closer than this too (0 = off; docs/planning.md)
  escalate_clearance_horizon_s: 1.0 # [s] ... over the plan's first this many seconds

vision:
  detector:
    type: nanodet                 # nanodet | centernet | hog
    model_path: models/nanodet_m416_coco.onnx   # bash tools/models/fetch_models.sh
    input_size_px: 416
    score_threshold: 0.35
    nms_iou_threshold: 0.5
    max_detections: 100
    classes: [person, bicycle, car, motorcycle]   # COCO names or ids
    allow_hog_fallback: false     # no model -> OpenCV's HOG people detector
    centernet:                    # MobileNetV3-CenterNet (type: centernet)
      model_path: models/centernet_mbv3_512_coco.onnx
      score_threshold: 0.3
      nms_iou_threshold: 0.5
      max_detections: 100
    hog:
      upscale: 1.0
      hit_threshold: 0.0
      score_threshold: 0.5
      nms_iou_threshold: 0.4
  reacquire_reach_fraction: 0.5   # re-acquisition gate grows by this share of the distance
                                  #   travelled unseen (0 = off; docs/vision.md)
  tracker:
    backend: kcf                  # kcf | csrt | none (detector every frame)
    min_template_px: 64           # up-scale the search window so the box's short side >= this
    max_upscale: 3.0
    search_window_scale: 4.0
    kcf_detect_threshold: 0.2
    detect_every_n_frames: 2       # detector every 2nd frame (flight default; library default 5)
    min_association_iou: 0.3
    reacquire_distance_diagonals: 1.0
    lost_timeout_s: 2.0
    max_unconfirmed_detections: 2
    target_class: any             # any | COCO name | id
    min_target_height_px: 12
  ground:
    ground_z_m: 0.0
    max_range_m: 150.0
    min_depression_deg: 1.146     # or min_depression_rad: 0.02
    march_step_m: 0.5
  filter:
    model: auto                   # auto (CV people, CTRV vehicles) | cv | ctrv
    cv_accel_sigma_mps2: 0.3
    ctrv_accel_sigma_mps2: 1.0
    ctrv_yaw_accel_sigma_radps2: 0.3
    init_speed_sigma_mps: 1.5
    init_yaw_sigma_rad: 3.0
    init_yaw_rate_sigma_radps: 0.5
    meas_base_sigma_m: 0.15
    meas_pixel_sigma_px: 2.0
    meas_max_sigma_m: 30.0
    heading_random_walk_radps: 0.5
    gate_chi2: 30.0
    reset_after_s: 3.0
    coast_hold_s: 1.0             # [s] lost this long: the forecast velocity starts to decay
    coast_velocity_tau_s: 0.0     # [s] ... with this time constant (0 = off: constant velocity)
    person_centre_height_m: 0.9
    vehicle_centre_height_m: 0.75
  heading:
    velocity_min_speed_mps: 0.4
    velocity_min_sigma_rad: 0.05
    cnn: false                    # the trained network (see docs/vision.md)
    cnn_model_path: tools/heading/heading_cnn.onnx
    cnn_input_size_px: 32
    cnn_context: 1.25
    cnn_sigma_deg: 17.19          # or cnn_sigma_rad
    cnn_min_box_height_px: 16
  gimbal:
    desired_u: 0.5
    desired_v: 0.5
    kp_per_s: 4.0
    kd: 0.1
    max_rate_degps: 85.9          # or max_rate_radps: 1.5
    max_accel_radps2: 8.0
    min_pitch_deg: -28.6
    max_pitch_deg: 90.0
    deadband_rad: 0.002
    search_after_s: 1.0           # [s] lost this long: sweep the camera around the estimate ...
    search_amplitude_deg: 60.0    # ... +- this much in yaw (0 = off: stare; docs/vision.md)
    search_period_s: 5.0          # [s] period of the sweep
    search_min_range_m: 12.0      # [m] the sweep looks at the ground at least this far away

control:
  rate_hz: 50.0                 # [Hz] setpoint rate of the flight-control stage (>= 20)
  safety_margin_m: 1.0          # [m] setpoints (and the path to them) closer than this to a
                                #     known obstacle or unknown space are refused: hold instead
  stale_timeout_s: 1.0          # [s] a trajectory older than this is not flown: hold
  interpolation: cubic          # cubic | linear
  max_feedforward_speed_mps: 15.0
  braking_decel_mps2: 4.0       # [m/s^2] speed toward a known obstacle is limited so the vehicle
                                #     can stop this hard before it (0 = off)

runtime:
  planner_rate_hz: 5.0          # [Hz] re-planning rate
  map_publish_period_s: 0.2     # [s] distance-map snapshot period
  drone_radius_m: 0.35          # [m] collisions are counted below this true clearance
  progress_period_s: 5.0        # [s] simulated time between progress lines
  sim_step_s: 0.01              # [s] executor step: telemetry sampling and tick resolution
  ring_capacity: 8              # slots of the LiDAR scan ring buffer (integer, 2..4096)
  max_estimate_age_s: 2.0       # [s] no plan on an older actor estimate (camera stalled)
  max_map_age_s: 3.0            # [s] no plan on an older map (LiDAR stalled)
  stage_stuck_after_s: 3.0      # [s] a stage holding one message longer withholds the watchdog
  unstick_refusal: 0.5          # follower refusing this much of the recent past: plans keep
                                #   its clearance (0 = off; docs/planning.md, "Unsticking")
  refusal_time_constant_s: 1.0  # [s] time constant of that measure
  lockstep_opencv_threads: 0    # OpenCV workers in lock-step runs: 0 = on the stage threads
                                #   (repeatable bit for bit); N = faster with the network, not
                                #   promised repeatable (docs/vision.md)

# Real camera (--camera v4l2:|gst:|file:). Without fx/fy/cx/cy the run uses a pinhole of 80 deg
# horizontal field of view at the stream's size and warns. See docs/sensors.md.
# camera:
#   width: 1280
#   height: 720
#   fx: 910.0
#   fy: 910.0
#   cx: 640.0
#   cy: 360.0
#   distortion: [-0.30, 0.09, 0.0, 0.0, 0.0]   # k1 k2 p1 p2 k3 (OpenCV plumb-bob)
#   mount: {xyz: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}   # camera in the gimbal frame

# DJI Onboard-SDK adapter (--flight dji; flight builds only). See docs/deploy.md.
# dji:
#   device: /dev/ttyUSB0
#   baud_rate: 921600
#   app_id: 0
#   app_key: "your-app-key"
