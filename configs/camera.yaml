# The simulated Intel RealSense D435i (issue 4). Colour and aligned depth share these intrinsics.
intrinsics: {width: 640, height: 480, fx: 610.0, fy: 610.0, cx: 320.0, cy: 240.0}
clip: [0.05, 5.0]                 # renderer near and far planes, m
min_range: 0.28                   # D435i minimum depth at 640 x 480: nearer reads as 0 (no data)
max_range: 3.0                    # farther reads as 0
noise_per_m2: 0.01                # depth sigma = this * z^2: 4 cm (2 %) at 2 m, as Intel specifies
grazing_deg: 78.0                 # no depth where the ray meets the surface farther than this from its normal
edge_jump: 0.02                   # m; no depth on pixels beside a depth jump this large (stereo shadow)
fixed:                            # on a tripod at the shelf's front left corner, looking in and down
  eye: [-0.3, -0.36, 0.34]
  target: [0.02, 0.2, 0.0]
  arm_park: [-1.6, -1.1, 0.0, -2.6, 0.0, 1.55, 0.785]   # the arm swung aside (towards the tub) for the shot
fixed_right:                      # a second tripod, at the front right corner (the first one mirrored): it sees
  eye: [0.3, -0.36, 0.34]         # the right and back of what hides behind others from the left
  target: [-0.02, 0.2, 0.0]
  arm_park: [-1.6, -1.1, 0.0, -2.6, 0.0, 1.55, 0.785]   # the same arm park: out of both tripods' view
wrist:                            # optical frame in the wrist_camera link (the URDF's mount)
  position: [0.0, 0.0, 0.0]
  rpy: [0.0, 0.0, 0.0]
  view_eye: [0.0, -0.05, 0.30]    # where the arm holds the wrist camera to look into the shelf
  view_target: [0.0, 0.22, 0.0]
  view_seed: [-0.1, -0.9, -0.07, -3.06, -2.93, 3.40, 1.23]   # IK starts here (then home, then random):
                                  # the view folds the arm near its joint limits, where random restarts often miss
look_period_s: 1.0                # s between the views of a look-around (the arm moving the wrist camera)
frame_ids:                        # TF frames in bags (docs/recordings.md); a camera's own frames are <camera_name>_link, ...
  world: world                    # the shelf frame: the board's top surface at z = 0
  base: base_link                 # the robot's base (panda_link0 on a Panda): --extrinsics hangs a camera on it;
                                  # where it stands in the world: cell.robot (configs/cell.yaml)
  color_in_link: [0.0, 0.015, 0.0]  # m: a D435's colour imager in its camera_link, as record writes the tree
