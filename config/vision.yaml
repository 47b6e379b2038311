# Example `vision:` section (every key shown with its default). Load with
# cinepilot::vision::loadVisionConfig("config/vision.yaml"); the same section can live inside
# the main config file. Unknown keys and bad values are errors that name the key.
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
  tracker:
    backend: csrt                 # csrt | kcf | none (detector every frame)
    min_template_px: 64           # kcf: up-scale the search window so the box's short side >= this
    max_upscale: 4.0
    search_window_scale: 6.0      # crop of this many box sizes (kcf; csrt only when up-scaled)
    kcf_detect_threshold: 0.2
    csrt_template_size_px: 100    # OpenCV default 200
    csrt_max_grid_cells: 30       # cap on CSRT's feature grid side (cost bound for small boxes)
    csrt_number_of_scales: 9      # OpenCV default 33
    csrt_scale_step: 1.04         # OpenCV default 1.02
    csrt_use_segmentation: false
    csrt_min_area_px2: 0          # 0: never up-scale small boxes for csrt (measured worse)
    csrt_min_window_px: 160
    detect_every_n_frames: 5
    detect_every_frame_while_lost: true
    min_association_iou: 0.3
    reacquire_distance_diagonals: 1.0
    reacquire_gate_growth_per_s: 2.0    # gate grows by this many box diagonals per second lost
    reacquire_max_size_ratio: 2.0
    reacquire_min_appearance: 0.3       # colour-thumbnail correlation a re-acquired box needs
    track_min_appearance: 0.0           # below it the tracker's own box is distrusted (lost)
    appearance_learning_rate: 0.1
    reinit_on_detection_iou: 2.0        # > 1: never re-initialise on a confirming detection
    lost_timeout_s: 2.0
    max_unconfirmed_detections: 2
    switch_after_unconfirmed_detections: 3   # after this many unconfirmed runs a persistent detection wins
    confirm_by_containment: true        # a detection centred in the tracked box confirms it
    resize_below_iou: 0.5               # confirmations below this IoU ...
    resize_min_scale_ratio: 1.6         # ... and this size factor ...
    resize_after_detections: 2          # ... this many in a row: re-size the box to the detection
    max_unconfirmed_s: 0.0              # 0: off here; flight default 1 s (docs/vision.md)
    learn_appearance_only_when_confirmed: true
    reacquire_gate_sigmas: 3.0
    acquire_confirmations: 1            # flight default 2
    target_class: any             # any | COCO name | id
    min_target_height_px: 12
    roi_detection: true           # detector on a crop around the forecast while a target is held
    roi_min_px: 416
    roi_box_multiple: 8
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
  measurement_max_unconfirmed_s: 0.0   # 0: off here; flight default 0.4 s
  reacquire_reach_fraction: 0.0  # gate grows by this share of the distance travelled unseen (0 = off here; flight default 0.5)
  measurement_border_px: 0.0           # 0: off here; flight default 2 px
  measure_confirming_detection: true   # the filter measures the confirming detection's box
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
    search_amplitude_deg: 0.0     # ... +- this much in yaw (0 = off here; flight default 60)
    search_period_s: 5.0          # [s] period of the sweep
    search_min_range_m: 12.0      # [m] the sweep looks at the ground at least this far away
