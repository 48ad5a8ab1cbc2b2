# Realistic profile: what a lab quadruped with a RealSense D455 and a RS-Helios16 sees.
# Every field is documented in docs/simulator.md (and artmap/sim/profile.py).
name: realistic
description: >-
  D455 depth noise (sigma = 0.005 z^2, patchy), flying pixels, holes and dropouts;
  Helios16 +-2 cm range noise and sweep distortion; 1 deg / 2 cm lidar-camera
  extrinsic error; unsynchronised lidar with a 30 ms clock offset; quadruped gait
  and a few cm of localization error; an imperfect segmentation network.
camera:                     # D455 depth mode 640 x 360 (16:9, square pixels at 87 x 58 deg)
  width: 640
  height: 360
  hfov_deg: 87.0
  vfov_deg: 58.0
  rate_hz: 5.0
  min_range: 0.4
  max_range: 20.0
  noise_k: 0.005            # vendor spec: <= 2 % RMS at 4 m
  noise_correlated: 0.5
  noise_correlation_px: 16
  flying_pixels: 0.5
  flying_min_jump: 0.15
  holes: 0.03
  hole_size_px: 12
  frame_dropout: 0.02
lidar:
  rings: 16
  fov_deg: [-15.0, 15.0]
  h_step_deg: 0.2
  rate_hz: 10.0
  min_range: 0.2
  max_range: 150.0
  noise: 0.02               # vendor spec: +-2 cm
  dropout: 0.02
  sweep: true
calibration:
  rotation_error_deg: 1.0
  translation_error_m: 0.02
timing:
  lidar_clock_offset_s: 0.03
  random_phase: true
pose:
  gait_freq_hz: 2.0
  gait_z_m: 0.015
  gait_roll_deg: 1.0
  gait_pitch_deg: 1.0
  localization_xy_m: 0.03
  localization_yaw_deg: 0.5
detector:
  p_max: 0.9
  area_50_px: 230
  area_slope: 2.0
  min_area_px: 25
  boundary_px: [-2, 3]
  bleed_probability: 0.3
  bleed_px: 10
  confusable_objects: 0.05
  confusion_rate: 0.4
  random_confusion: 0.01
  false_positives: 0.05
  fp_size_px: [15, 60]
