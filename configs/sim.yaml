# The simulated world and its robot (issue 3). Lengths in metres, the scene's world frame.
physics:
  time_step: 0.004166666666666667   # 1/240 s, PyBullet's default
  gravity: -9.81
  settle_steps: 120                 # steps to let a freshly built world come to rest
# The shelf, the robot's base and the tub's place and size are the cell's (configs/cell.yaml).
tub:                                # how the arm puts removed obstacles down in the cell's drop-off tub
  release_heights: [0.01, 0.02, 0.03, 0.04]   # the object's bottom above the tub's floor when let go, lowest
                                    # the arm reaches straight down first: set down upright inside the rim, not dropped
                                    # over it (a tall object dropped topples out); a filling tub leaves the wrist,
                                    # which hangs 8 cm below the tool, no room to go all the way down
  drop_headings_deg: [0, 30, -30, 60, -60, 90, -90]   # tool headings tried over the tub
  spot_offset: 0.07                 # release spots: a spot_grid x spot_grid grid, this far apart,
  spot_grid: 5                      # about the tub's middle (a finer grid than the objects' size: beside a
                                    # set-down object there is often room for the wrist)
  spot_order: far_first             # far_first: the tub filled from its far side towards the robot, free spots
                                    # first, so the hand never reaches down past what it set down before;
                                    # emptiest: the spot farthest from every set-down object first
  max_spot_plans: 3                 # spots a carrying path is planned to before giving up
  arm_clearance: 0.01               # m between the arm and anything on the way down into the tub, where a spot allows
  carry_clearance: 0.03             # m: carried to above a spot, the object's bottom this far over the rim
  back_off: 0.08                    # rise straight up this much after letting go
robot:
  home: [0.0, -1.1, 0.0, -2.6, 0.0, 1.55, 0.785]
  joint_speed: 1.5                  # rad/s, max joint velocity when driving a path
  arm_force: 240.0                  # N·m, motor limit per joint
  converge_steps: 240               # steps allowed at a path's end to settle on its last waypoint
objects:
  mass: {box: 0.25, cylinder: 0.2, cup: 0.15}    # kg, when the scene gives none
  lateral_friction: 0.9
  spinning_friction: 0.002
  rolling_friction: 0.0001
  sleep_threshold: 1.0e-4           # an object whose squared speeds (m/s, rad/s) sum below this for Bullet's 2 s
                                    # sleeps until something touches it: a box resting on the board jitters at a few
                                    # mm/s in the solver and creeps ~0.1 deg per 10 s with nothing touching it, which
                                    # over an episode turns a neighbour past a knife-edge grasp (1266979667, N = 16,
                                    # docs/design.md "Resting objects sleep"); null: none sleeps
  # Paint for objects whose scene gives no colour: the target in the colour perception looks
  # for (configs/perception.yaml target.color), the others in turn from a palette of distinct
  # hues, as on a real shelf, so neighbours differ in colour as well as in depth.
  target_color: [0.95, 0.45, 0.1]
  palette:
    - [0.30, 0.55, 0.85]
    - [0.35, 0.75, 0.35]
    - [0.60, 0.40, 0.80]
    - [0.25, 0.75, 0.75]
    - [0.90, 0.85, 0.30]
    - [0.90, 0.50, 0.70]
    - [0.55, 0.55, 0.55]
    - [0.65, 0.75, 0.30]
    - [0.40, 0.40, 0.85]
    - [0.80, 0.30, 0.40]
    - [0.30, 0.60, 0.50]
    - [0.75, 0.65, 0.85]
gripper:
  force: 60.0                       # N per finger when closing
  pad_friction: 1.5
  hold_force: 200.0                 # N, strength of the grasp once both pads touch
  close_steps: 150
  open_steps: 60
  min_contact_pads: 2               # pads touching the object before it counts as held
grasp:
  height_fraction: 0.5              # pads at this fraction of the object's height ...
  min_height: 0.085                 # ... but no lower: the wrist hangs ~8 cm below the tool axis
  top_clearance: 0.02               # ... and no higher than the object's top minus this
  pregrasp_clearance: 0.08          # pre-grasp pinch point this far in front of the shelf
  wall_clearance: 0.05              # ... or, for a line that meets a side wall first, with the tool
                                    # this far from the wall inside the shelf
  tool_length: 0.26                 # pinch point to the Panda's wrist along the tool axis (0.156 + 0.107)
  min_approach: 0.06                # but never a straight approach shorter than this
  short_approach: true              # a full approach line whose IK gives out part of the way (a deep object, the
                                    # arm at full stretch near the front) falls back, once every direction's full line
                                    # has failed, on the part it reached: the pre-grasp inside the shelf, reached by
                                    # free-space motion as for a side wall (docs/design.md, "Shortened approach")
  short_approach_margin: 0.02       # ... ending this far short of where IK gave out (and inside the shelf front)
  lift: 0.015                       # lift before retreating, below the top board
  pullout_margin: -0.0005           # m kept between the held object and its neighbours while lifting and pulling it
                                    # out: closing pads can leave it touching one, and sliding past is no collision;
                                    # negative tolerates the sub-millimetre overlap Bullet leaves between resting bodies
  pullout_brush: true               # a pull-out the held object, as the pads left it, would brush a neighbour on (the
                                    # plan, with it as planned, cleared them) is still driven: the arm checked against
                                    # everything, the held object's contacts left to physics and the judge, and failing
                                    # that the fingers' round it too (the arm and hand body still checked); false: refused
  pinch_to_palm: 0.05               # pinch point to the 2F-85 housing's face (0.156 - 0.106, the URDF)
  palm_clearance: 0.005             # kept between a deep object and the housing
  pad_half_length: 0.01875          # half the 37.5 mm pad, along the approach (the URDF)
  fingertip_overhang: 0.0           # how far the fingertips may pass the object's centre line
  shallow_backoff: 0.005            # a box whose grasp pose meets a neighbour at every IK solution is tried again
                                    # with the pads this much shallower, both still wholly on it: the 2F-85's outer
                                    # finger links stand ~2 cm beside the pads at the tip (0: off)
  slip_distance: 0.1                # a held object farther than this from the pinch point has slipped
  direction_margin: 0.01            # m: approach lines that stay free with every other footprint grown
                                    # this much (or pipeline.grasp_sigma_k pose_sigma) are tried first
  squaring_clearance: 0.005         # m: ... and, among those, directions whose closing turns a box square to the pads
                                    # without bringing it this close to a neighbour (or closer than it stands)
  squaring_step_deg: 2.0            # that turn followed in steps of at most this
motion:
  world: pinocchio                  # where collision checks and IK are answered: pybullet (pose the multibody, ask
                                    # for contacts; iterative IK) or pinocchio (the compiled planning world: distance
                                    # thresholds in coal, closed-form IK; docs/planning-world.md). Paths are driven in PyBullet either way
  ik_q7_step: 0.05                  # rad between the seventh-joint values the closed-form IK sweeps (119 over its range)
  ik_cache_poses: 64                # the last this many poses' closed-form IK answers are kept per world (about 20 kB
                                    # each): a grasp pose is solved again per IK solution tried, preshape and state
  line_cache_lines: 512             # the last this many straight lines' waypoints are kept per world (about 3 kB each):
                                    # the hook plans the same approach, lift and way back in each state it asks about
  max_checks: 100000                # collision checks RRTConnect may make per joint-space query (about 3-4 s
                                    # on an idle core): a count, not seconds, so whether a path is found does not
                                    # depend on how busy the machine is
  segment_check_step: 0.005         # rad of joint motion between collision checks on any path the arm drives (0.02 let
                                    # a hand cut the shelf board edge between checks, and the arm jammed on it)
  home_clearance: 0.004             # m: the way home keeps this from everything where it can (the fast swing lags its path);
                                    # below the home pose's own 4.8 mm (coal) / 5.2 mm (Bullet) from the shelf top, or no way home has room
  home_escape_step: 0.02            # rad: above the tub, how far a straight move home may start inside the arm's own contact distance
  rrt_check_step: 0.06              # rad between checks while RRTConnect searches (OMPL's default 1 % of the extent is 0.13);
                                    # its path is re-checked at segment_check_step and, while that fails, searched again at half the step
  cartesian_step: 0.005             # m between IK waypoints of approach and retreat
  max_joint_step: 0.25              # rad; a bigger jump between waypoints means IK flipped
  collision_margin: 0.001           # closer than this to an obstacle counts as a collision
  sigma_margin_k: 2.0               # the arm keeps this many pose_sigma from a perceived object (the robot's belief) ...
  sigma_margin_cap: 0.015           # m: ... at most this
  held_margin: 0.005                # the same for an object carried to the tub, which sways in the hand
  ik_attempts: 25
  grasp_ik_solutions: 4             # distinct IK solutions tried per grasp orientation
  ik_iterations: 200
  ik_position_tol: 0.002
  ik_orientation_tol: 0.02          # rad
  ik_refine_fraction: 0.1           # a first IK answer off by more than this share of the tolerances is refined once more
  line_ik_iterations: 4             # Newton steps from the last waypoint of a straight line before the full IK solve; 0: always the full solve
  line_ik_position_tol: 0.00001     # m: a waypoint's Newton steps stop this close to the line ...
  line_ik_orientation_tol: 0.0001   # rad: ... and this close to the tool orientation
  line_ik_damping: 0.01             # damped least squares (m or rad): keeps a step bounded near a singularity
  line_ik_fd_step: 0.00001          # rad: joint step of the finite-difference Jacobian
  simplifier: rope                  # how an RRTConnect path is shortened: rope (vertex reduction around one rope
                                    # shortcut), ompl (OMPL's whole simplify, a third more checks per grasp), none
  simplify_rounds: 200              # simplifier ompl: cap on its rounds per path (it converges in 25-90); 0: none
  max_directions: 10                # free approach directions tried per grasp before giving up (where more are free:
                                    # the best and the rest spread in angle over the sector, execution/feasibility.py)
  why_directions: 3                 # of those, how many are planned again with the shelf otherwise empty when all
                                    # fail, to name the objects the arm would hit (the feasibility hook's "why")
reach_map:                          # where the arm can hold a horizontal grasp at all (execution/reach_map.py):
  enabled: true                     # directions it never reaches are not given to the motion planner
  file: null                        # null: the map shipped in the package; `shelfpick reach-map` builds one
  bearings_deg: [-80.0, 80.0, 10.0] # pinch point's bearing from the base's facing direction (+y): lo, hi, step
  offset_step_deg: 7.5              # approach angle off the direction to the base, over model.sector_deg
  heights: [0.085, 0.14, 0.2]       # grasp heights (pads above the shelf surface)
  radii: [0.2, 1.1, 0.05]           # coarse scan of a ray: pinch point to base, m: lo, hi, step
  refine: 0.005                     # each end of a ray's reach found to within this (bisection)
  margin: 0.02                      # m: this far beyond every neighbouring ray's reach still counts as within it
  ik_restarts: 4                    # random IK restarts per sample, besides the last sample's answer and home
  seed: 0
judge:
  max_shift: 0.02                   # an unchosen object moved more than this failed the episode
  max_tilt_deg: 20.0
replan:                             # a plan-once algorithm (global, optimal, ...) in `sim`, which sees the world as it is:
  enabled: true                     # after a removal that moved an object still on the shelf, the same algorithm plans
                                    # again from the poses as they are now, the removals done kept (as `local`, which
                                    # decides on every look, profits from an object nudged or freed); false: plan once
  max_shift: 0.003                  # m: moved, when this much farther in the plane than the plan had it ...
  max_turn_deg: 3.0                 # ... or turned this much (a cylinder's turn shows nowhere and does not count)
  shorter: true                     # with enabled: after a removal that moved nothing beyond the tolerance, plan again
                                    # on the poses as they are all the same, and take the new plan only when it removes
                                    # strictly fewer than what is left of the plan followed (that one was checked by the
                                    # arm when made and still stands); K then never grows against planning once, and
                                    # shrinks where the shelf as it is allows a shorter plan. false: plan again only on
                                    # a move beyond the tolerance
render:
  width: 480
  height: 360
  every_steps: 24                   # one GIF frame every this many physics steps
  camera_eye: [0.9, -1.1, 0.9]
  camera_target: [0.1, 0.1, 0.05]
  fov_deg: 50
# What the objects look like to the cameras (issue 17; docs/appearance.md). `flat` paints each
# object one colour (objects.palette), as before; `printed` wraps each object's visible surfaces
# in an image: built-in procedural prints, or images from `textures`. Geometry, collision shapes,
# the scene file and the ground truth are the same in every mode.
appearance:
  mode: flat                        # flat | printed
  textures: null                    # folder of PNG/JPEG images the objects wear (implies printed); an image may be
                                    # worn by several objects, never the target's
  target_texture: null              # image file the target wears (implies printed); no other object wears it
  cylinder_segments: 48             # facets around a printed cylinder or cup body (its collision shape stays round)
  print:                            # the built-in procedural prints
    pixels_per_m: 1200              # print resolution on the object's surface (the D435i sees ~700 px/m at 0.9 m)
    max_side_px: 1024               # ... capped at this many pixels per image side
    keep_main_colour: true          # true: the object's palette colour stays the ground (as the flat paint);
                                    # false: ground and accents drawn at random
    main_share: [0.45, 0.7]         # with keep_main_colour, share of the surface the ground keeps at least
    colours: [2, 4]                 # accent colours per object besides the ground
    min_colour_distance: 0.25       # RGB distance (0-1 units) between an accent and the ground ...
    colour_tries: 16                # ... sought among this many draws (else the farthest of them)
    stripes: {probability: 0.7, count: [1, 3], width: [0.05, 0.22]}   # bands across the print, width as height share
    blocks: {probability: 0.5, count: [1, 2], size: [0.2, 0.5]}     # solid rectangles, side as a share of the face
    label:                          # a white label with rows of dark text-like dashes
      probability: 0.7
      size: [0.35, 0.7]             # sides as a share of the front face
      margin: 0.1                   # share of the label kept clear round the marks
      marks: [3, 7]                 # rows of marks
      mark_height: [0.06, 0.12]     # a row's height as a share of the label's
      dash: [1.0, 5.0]              # a dash's length, in row heights
      gap: 0.7                      # between dashes, in row heights
      colour: [0.97, 0.97, 0.95]
      mark_colour: [0.12, 0.12, 0.14]
    logo: {probability: 0.6, size: [0.15, 0.35], ring_probability: 0.5, ring_inner: 0.55}   # a disc, or a ring
                                    # (inner radius this share of the outer), in an accent colour; diameter as face share
  lighting:
    random: false                   # true: every frame draws its own light from the ranges below (the camera's rng);
                                    # false: PyBullet's fixed light, frames as without this section
    direction: [-50.0, 30.0, 100.0] # PyBullet's default light direction (z up), the jitter's centre
    direction_jitter_deg: 35.0      # the drawn direction within this angle of `direction`
    colour_jitter: 0.15             # each RGB channel of the light colour in [1 - this, 1]
    ambient: [0.45, 0.7]            # ambient, diffuse and specular coefficients drawn from these ranges
    diffuse: [0.25, 0.5]            # (PyBullet's fixed light: 0.6, 0.35, 0.05)
    specular: [0.0, 0.4]
# `run BAG --execute` (docs/twin.md): the world built from what perception made of a recording.
twin:
  arm_pose: [-1.6, -1.1, 0.0, -2.6, 0.0, 1.55, 0.785]   # the arm swung aside while the twin's camera renders a
                                  # recorded view (the tripods' arm_park: out of their view)
  depth_noise: false              # the twin's render without the D435i's range noise (the recording has it once)
  shelf_tolerance: 0.01           # m: a pixel is compared when either image shows a point within this of the shelf's volume
  heat_max_mm: 20.0               # the depth-difference picture's colour scale runs from -this to +this
  off_mm: 20.0                    # a compared pixel is "off" beyond this |difference| (3 sigma of the D435i's noise
                                  # at 0.8 m): a missed, phantom or misfitted object shows as a share of such pixels
  colour_gain_max: 3.0            # the twin paints a perceived colour brighter by the gain the target's known colour
                                  # shows (perceived under the recording's light), at most this much either way
  gif: true                       # run --execute animates the episode into the report (retrieval.gif)
