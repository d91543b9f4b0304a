# PushLab's default vision profile: the marker convention (docs/vision.md) and the virtual camera.
# Colours: BGR channel order; HSV with hue in [0, 180) (degrees / 2), saturation and value in [0, 255].
# Every key is required; `pushlab vision detect IMAGE --config FILE` reads a profile.

markers:
  box:                      # green rectangle
    hsv_low: [45, 90, 40]
    hsv_high: [80, 255, 255]
    paint_bgr: [60, 170, 60]
    min_area_px: 400        # the 120 x 80 box covers 9600 pixels at 1 pixel per unit
  robot:                    # blue discs
    hsv_low: [98, 90, 40]
    hsv_high: [125, 255, 255]
    paint_bgr: [200, 90, 30]
    min_area_px: 12         # a robot of radius 5 covers 78 pixels
  fixed:                    # purple discs: round posts
    hsv_low: [132, 90, 40]
    hsv_high: [165, 255, 255]
    paint_bgr: [160, 50, 140]
    min_area_px: 20
  removable:                # orange squares: blocks
    hsv_low: [6, 90, 40]
    hsv_high: [26, 255, 255]
    paint_bgr: [30, 140, 240]
    min_area_px: 20
  floor_bgr: [200, 200, 200] # light grey: no saturation, so no marker class

detection:
  square_fill_min: 0.81     # blob area / its bounding rectangle (grown to the edge): disc 0.785, square 1 (0.83-0.93 blurred, noisy)
  black_level: 16           # brightest pixel below this: the frame is all black
  roi_tracking: true        # look only around last frame's blobs and where a coarse scan sees colour
  scan_scale: 4             # the coarse scan samples every 4th pixel of every 4th row (1/16 of the pixels)
  roi_margin_px: 16

calibration:
  arena_width: 950          # without a homography the whole frame is this arena, y flipped
  arena_height: 700
  # homography (optional): 3 rows of 3 numbers, pixel (u, v, 1) -> world (x, y, 1);
  # `pushlab vision calibrate` computes one from four marked points.

camera:
  stale_after_s: 0.5        # no fresh frame for 0.5 s: the world state is stale, pushing stops
  give_up_after_s: 30       # no fresh frame for 30 s: the run ends with an error
  open_timeout_s: 5

virtual_camera:             # the simulator's overhead camera
  width: 950                # 1 pixel per unit on the 950 x 700 arena
  height: 700
  noise_sigma: 4            # grey levels
  blur_sigma: 0.8           # pixels
  gain: 1.0                 # lighting
  gradient: 0.0
  tilt_deg: 0

tracking:
  match_distance: 30        # units: a blob this close to a track's last position continues it
  memory_frames: 5
