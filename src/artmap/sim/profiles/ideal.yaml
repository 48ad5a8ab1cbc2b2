# Ideal profile: Gazebo-like sensors, perfect calibration, timing and localization.
# Every field is documented in docs/simulator.md (and artmap/sim/profile.py).
name: ideal
description: Gazebo-like sensors (small Gaussian noise), perfect calibration and timing
camera:                     # D455 depth mode 640 x 360 (16:9, square pixels at 87 x 58 deg)
  width: 640
  height: 360
  hfov_deg: 87.0
  vfov_deg: 58.0
  rate_hz: 5.0
  min_range: 0.4
  max_range: 20.0
  noise_k: 0.001            # Gazebo depth cameras: small Gaussian noise
  noise_correlated: 0.0
  flying_pixels: 0.0
  holes: 0.0
  frame_dropout: 0.0
lidar:
  rings: 16
  fov_deg: [-15.0, 15.0]
  h_step_deg: 0.2
  rate_hz: 10.0
  min_range: 0.2
  max_range: 150.0
  noise: 0.01               # Gazebo lidar plugin Gaussian noise
  dropout: 0.0
  sweep: false
calibration:
  rotation_error_deg: 0.0
  translation_error_m: 0.0
timing:
  lidar_clock_offset_s: 0.0
  random_phase: false
pose:
  gait_z_m: 0.0
  gait_roll_deg: 0.0
  gait_pitch_deg: 0.0
  localization_xy_m: 0.0
  localization_yaw_deg: 0.0
detector:
  p_max: 0.97
  area_50_px: 150
  area_slope: 2.0
  min_area_px: 20
  boundary_px: [-1, 1]
  bleed_probability: 0.1
  bleed_px: 6
  confusable_objects: 0.0
  confusion_rate: 0.0
  random_confusion: 0.0
  false_positives: 0.0
