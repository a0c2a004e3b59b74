# Point clouds to scene files (issue 4).
detector: hybrid                  # geometric | learned | hybrid (perception/detectors.py; docs/detector.md): hybrid
                                  # is the best on printed objects (docs/results.md) and within 0.3 s a frame
threads: 1                        # BLAS and OpenCV threads while a frame is perceived (perception/threads.py; 0: as
                                  # the libraries choose, a thread per core): one BLAS thread cut the CPU time per frame
                                  # 231 -> 182 ms median on 10 recorded N = 10 scenes wearing photographs, 250 -> 175 on
                                  # built-in prints, the answers the same (docs/results.md)
topics:                           # realsense-ros names (docs/recordings.md); camera topics are relative to the
  color: color/image_raw          # camera's namespace, /<camera_name>/<camera_name>/ (ROS 2) or /<camera_name>/ (ROS 1)
  color_info: color/camera_info
  depth: aligned_depth_to_color/image_raw       # used when present (align_depth.enable:=true) ...
  depth_info: aligned_depth_to_color/camera_info
  depth_raw: depth/image_rect_raw               # ... otherwise this, registered into the colour camera
  depth_raw_info: depth/camera_info
  depth_to_color: extrinsics/depth_to_color     # the wrapper's depth -> colour extrinsics, if /tf_static lacks them
  tf: /tf
  tf_static: /tf_static
  ground_truth: /shelfpick/ground_truth
# where the shelf is (workspace, top board, robot base): the cell (configs/cell.yaml, --cell FILE)
cloud:
  surface_clearance: 0.004        # points this close above the board belong to it
  top_clearance: 0.01             # points this close below the top board's underside (cell.shelf.clear_height) are dropped
  crop_margin: 0.01               # m beyond the workspace still kept (fits near the edge)
  plane_band: 0.02                # the board's RANSAC plane is fitted to points within this of z = 0
  plane_distance: 0.003           # RANSAC inlier distance
  median_px: 5                    # median filter on depth before differencing neighbours
  fit_window_px: 7                # fits see each pixel's depth averaged over this many pixels of its
                                  # image column inside its own instance (odd; 1: as read)
  seed: 0                         # RANSAC's sampling
segment:                          # perception/segment.py: cut on geometry; a colour border cuts only where it agrees
  depth_jump: 0.008               # m between neighbouring points that cuts two instances ...
  depth_jump_per_m: 0.01          # ... plus this per metre of range (noise and pixel footprint grow)
  # a step or a concave crease (one object's side face meeting another's front) smaller than the jump also cuts:
  # where one side of an edge stands in front of the other's tangent plane by more than seam_step. A change of
  # colour cuts only where that is so along the seam; print on one surface, or across a box's own convex
  # top-front crease, stays one object
  color_jump: 0.06                # chromaticity change (L1) that makes a seam worth judging
  seam_step: 0.004                # m
  seam_normal_px: 4               # tangent planes from the points this many pixels to either side, any colour
  step_blur_px: 7                 # steps without a colour change averaged over this many pixels along the edge
  seam_min_pairs: 8               # a colour seam with fewer pixel pairs with depth across it cannot be judged:
                                  # its cut stands
  min_pixels: 80                  # smaller fragments are dropped (or join the neighbour they border most)
  # parts of one object cut apart by an occluder (or a cup's handle by its own gap) are joined when they come
  # within join_gap in the shelf plane and either: the image gap between them is nearer than both (the occluder),
  # their tops agree and their surfaces continue into each other; or they share a colour and the gap shows no
  # background behind both, or one is an appendage of the other
  join_gap: 0.03                  # m
  join_occluded_share: 0.8        # of the gap's pixels with depth (not at either part's range) nearer than both;
                                  # "no background": at most 1 - this share of them behind both
  join_height_tol: 0.01           # m between the two tops
  join_surface_tol: 0.006         # m: each part's points near the gap this close (median) to the other's plane there
  same_look_min: 0.7              # colour histograms this similar (perception/appearance.py) count as one colour
                                  # (not the mean colour: a multicoloured print's mean is a grey like any other's)
  appendage_share: 0.25           # an appendage has at most this share of the other's pixels
target:
  id: target
  rule: color                     # color | nearest | image (perception/target_rules.py)
  color: [0.95, 0.45, 0.1]        # the target's colour (the simulator paints it so: sim.objects.target_color)
  max_color_distance: 0.08        # chromaticity L1 distance still counted as that colour
  position: null                  # [x, y] for rule: nearest
  image: null                     # a photo of the target (PNG/JPEG) for rule: image (or perceive --target-image)
  min_image_score: 0.5            # rule image: the best detection's appearance similarity (0..1) must reach this ...
  image_margin: 0.05              # ... and beat the second best by this much, or colour leaves the target open and
                                  # local features are asked (features:)
  view_share: 0.05                # rule image: each view of a detection that saw at least this share of the pixels
                                  # its fullest view saw is compared with the photo, the best counts (photographs, 90
                                  # scenes, 88 targets seen: without the hue rule the fullest view alone named 81; with
                                  # it the fullest alone 83, 0.5 84, 0.2 and 0.1 86, 0.05 and 0 87)
  hue_margin: 0.1                 # rule image, when neither colour nor features tell colour-tied detections apart:
                                  # the one that leads the others by this much in hue alone (appearance.hue_similarity)
  min_hue_share: 0.02             # ... a look or photo part with fewer of its pixels with a hue has no hue to compare
  photo_memo: 16                  # rule image: the descriptors (histograms, keypoints) of this many of the last photos
                                  # named are kept and reused for the same pixels (0: worked out at every perception)
  features:                       # rule image, when colour leaves it open: SIFT keypoints of the photo matched in each
                                  # detection's crop, verified by one affine map (perception/target_features.py)
    photo_sides: [256, 384]       # px, the photo's longer side at each level it is matched at (one level alone named
                                  # one target fewer of 88 on photographs; 256 and 512 the same as these, at 1.9 × the cost)
    contrast_threshold: 0.01      # SIFT's (OpenCV's default 0.04): rendered prints are shaded and low in contrast
    ratio: 0.8                    # Lowe's ratio test: the nearest photo descriptor this much nearer than the second
    ransac_px: 2.0                # camera px: a match agrees with the affine map this close
    ransac_iterations: 2000       # at most (OpenCV stops sooner once 99 % sure); its generator is seeded alike at
                                  # every call, so the same frames give the same counts
    min_inliers: 8                # this many verified matches name a detection (no non-target reached 7: 1188 of them
                                  # in 176 benchmark scenes) ...
    inlier_lead: 1.5              # ... unless another reaches min_inliers too and the best has not this many times its
    tie_inliers: 3                # of detections equally alike in colour, the one with this many more verified matches
look:                             # perception/appearance.py: a detection's colour histogram (target image, fusion)
  hue_bins: 18                    # 20° each
  saturation_bins: 3
  value_bins: 6                   # pixels without a hue (white, grey, black) by brightness (objects wearing grey
                                  # photographs, 30 scenes N = 5: 3 bins named 22 targets, 6 bins 23; built-in prints
                                  # N = 8 the same at both)
  min_saturation: 30              # of 255: less has no hue worth binning (pale prints keep theirs: at 60, 18 of 20
                                  # random-colour printed scenes named the target, at 30, 19)
  min_value: 40                   # of 255: darker has no hue worth binning
  hue_blur: 0.25                  # of a bin's count given to each neighbouring hue bin (light shifts hues a little)
  photo_strips: [2, 4]            # a photo is also matched by its vertical strips (k strips, alone and in neighbouring
                                  # pairs): a camera sees one or two faces of a pack, not the whole print
  photo_shading: [0.6, 0.7, 0.8, 0.9, 1.0]  # ... and at each of these brightnesses: a face is lit at a fraction of the
                                  # photo's light (PyBullet's ambient 0.6 up to full), white print turns grey
  crop_margin_px: 8               # a look keeps the frame's colour this far around the detection (SIFT finds no
                                  # keypoint within 5 px of an image's border)
occlusion:                        # an object partly hidden behind a nearer one: its fit is a lower bound
  ring_px: 6                      # pixels around an instance's outline looked at
  jump: 0.02                      # m nearer than the instance there = an occluder
  min_fraction: 0.1               # of the outline occluded before it counts
  sigma_xy: 0.006                 # m: pose_sigma of such an object at least this (planning grows it by k sigma)
hidden_handle:                    # a cup whose handle no fit found, seen again in the depth images of every view
                                  # (perception/handle_space.py)
  enabled: true
  step_deg: 3.0                   # directions looked along; a handle 8 mm wide is within 1.5 deg of one of them
  inner: 0.006                    # m past the fitted wall where the handle looked for starts (the wall's fit error
                                  # and silhouette noise stay clear of it) ...
  reach: 0.018                    # ... and where it ends: shorter than any handle of the simulator's cups (2-3 cm
                                  # past the wall, configs/generator.yaml), so a real one is never smaller
  radial_samples: 4
  z_low: 0.3                      # of the body's height: the simulated handles span 0.25-0.85 of it
  z_high: 0.8
  height_samples: 6
  margin: 0.015                   # m: a reading this much farther than a point saw through it (depth noise is
                                  # 0.01 z^2: 4 mm at 0.6 m, where the shelf's middle is)
  min_free_points: 3              # points of a direction one view saw through before the direction is ruled out
  evidence_inner: 0.008           # m past the wall: a cup whose handle no fit found, with points in a handle's place
  evidence_reach: 0.035           # from here to here, on no other object found, has its handle there (its yaw)
  evidence_halfangle_deg: 25.0    # one view's points within this of one direction (compact, as fit.handle_max_halfangle)
  evidence_clear: 0.005           # m: points this near another object's footprint are that object's
  evidence_min_points: 150        # points needed. Measured on the printed bench at N = 8 (30 scenes; not the N = 10
                                  # it is judged on): cups whose handle pixels a view saw but no fit found read
                                  # 158-772, direction 4-8 deg off; cups with the handle hidden 12-14; cans mostly
                                  # under 111 but four 228-1817 (mostly a neighbour whose fit fell short), so cans are left alone
  evidence_sigma_yaw: 0.2         # rad: yaw sigma of a handle found so
  evidence_half_width: 0.005      # m: a view sees the handle's face towards it, its middle this far behind (half the
                                  # simulator's 8-12 mm; on N = 8 the faces' own direction was 5-8 deg off, all one way)
  median_px: 5                    # the depth median-filtered over this many pixels for it, as cloud.median_px (3 or 5)
layout:
  step: 0.001                     # m: overlapping detections are pushed apart this much per round
  max_iterations: 200
max_fit_points: 3000              # an instance's points are thinned to at most this many for fitting
fit:                              # perception/shape_fit.py, fit_common.py, box_fit.py, round_fit.py, classify.py: one instance's points to a shape
  min_points: 30                  # fewer points than this is no object
  height_percentile: 98.0         # the top is this percentile of the points' heights (noise-robust max)
  top_band: 0.005                 # m below the top still counted as the top face
  min_top_points: 30              # a top face with fewer points is not used for the footprint
  inlier_tol: 0.006               # m from a fitted face or wall that counts as on it
  residual_trim: 0.05             # worst fraction of points left out of the residual
  edge_quantile: 0.02             # extents from these quantiles, not min/max (mixed pixels at edges)
  min_face_points: 30             # a box face needs this many points to give the yaw
  trusted_incidence: 1.29         # rad (74°, the sensor's 78° less 4°): a top seen more obliquely only bounds the depth
  prior_depth: 0.06               # m: a box's unseen depth when neither its top nor a second face is seen
  prior_depth_sigma: 0.02
  max_radius: 0.08                # a round fit larger than this is a flat face
  ransac_restarts: 1              # a round fit's start whose first refit runs past max_radius is no wall (a cup's
                                  # handle seen side-on, as many points as the body; printed N = 10, 163312383's
                                  # o4: a 1.2 m circle); the start is drawn again this often from the points
                                  # outside its band
  min_radius: 0.01                # a round fit thinner than this is a sliver of a box seen past an occluder
  handle_margin: 0.005            # m outside the wall where cup handle points start
  handle_min_points: 15
  handle_max_halfangle: 0.436     # rad (25°): a handle is compact around its direction
  unseen_handle_sigma_yaw: 1.047  # rad (60°): yaw uncertainty of a cup whose handle is hidden
  min_arc: 1.309                  # rad (75°) of wall a round fit must cover to be believed (90° lost walls
                                  # cut by an occluder that fitted 15 times better than the box)
  round_residual_ratio: 1.0       # a round fit wins over the box when its along-ray residual is at most this x the box's
  # partly hidden objects (perception/classify.py): against a box that guessed an extent (its σ the prior's),
  # a round fit is a candidate from guessed_arc of wall, and under min_arc it wins when its along-ray residual is
  # at most guessed_round_ratio x the box's. Printed N = 5/8/10 (90 scenes; views with 40-75° of wall against
  # such a box): cans and cups 0.14-2.26 x (23 of 27 under 0.85), boxes 0.95-2.91 x
  guessed_arc: 0.698              # rad (40°); the boxes' flat faces are kept out by max_radius
  guessed_round_ratio: 0.85
  round_family_max_ratio: 1.5     # the network's round (hybrid) does not stand for a round fit whose along-ray
                                  # residual is more than this x the box's (same 90 scenes, round fits the network
                                  # called round: boxes 1.76-5.28 x (7); of 536 cans and cups all but 1 under 1.14 x,
                                  # and that one a cup's fit 6.6 cm off, 22 x, its fused shape the other view's)
  edge_loss_px: 1.5               # pixels a box's silhouette ends short of its edges; span ends move out by as
                                  # much at the object's range (measured extents read 1.9 mm short, median,
                                  # without it; -0.2 mm with 1.5, on 60 stored two-tripod frames)
fuse:                             # perception/fuse.py: several views of one still scene
  border_px: 3                    # an instance this close to the image border is cut off by the frame:
                                  # its fit is only kept when no other view is fused with it
  min_seen: 0.02                  # a fit that saw less than this share of its object's sides (visible_fraction) and
                                  # guessed every extent is dropped: all of it came from the prior; 0: none dropped
  fragment_overlap: 0.01          # m: a later view's fit reaching farther than this into an object already
                                  # found is another fit of it; the fuller one stands ...
  min_new_visible: 0.25           # ... and one covered less than this is dropped outright (a sliver)
  same_look_min: 0.9              # two fits from different views whose looks are this similar (appearance.py) ...
  same_look_gap: 0.03             # ... with footprints this close (m) are one object too
  max_axis_gap_deg: 10.0          # two box fits of one object whose axes agree this well are merged axis by axis:
  guessed_extent_sigma: 0.01      # m; the better fit's extents with at least this sigma (guessed, as the
                                  # prior depth's 2 cm) are taken from the other fit where it measured them
  # a fit that guessed an extent (a sliver completed with the prior) whose seen surface lies on another object
  # found (all its extents measured, as fully seen) is a part of that object: solids do not interpenetrate
  enclosed_tol: 0.01              # m: a surface point this close to the other's footprint lies on it (stereo noise
                                  # at the shelf's back; slivers' points lay within 5 mm, median, on 30 N = 8 scenes)
  enclosed_share: 0.8             # of the fit's surface points (fragments: 92-99 %; real objects beside: <= 29 %)
  hidden_handle_max_gap_deg: 90.0 # a cup whose handle no view saw: two views' guessed yaws this close are averaged
                                  # (the handle points where both views' hidden sectors overlap); farther apart, the
                                  # fuller fit's guess stands
calibration:                      # shelfpick cell show: the cloud over the declared shelf (docs/cell.md)
  tolerance: 0.01                 # m outside the shelf's inner faces a point still counts as inside (noise on the
                                  # board's top and the walls' faces)
  max_points: 20000               # points drawn per view, evenly thinned
  surface_band: 0.03              # m: the points within this of a declared surface (the board's top, a wall's inner
                                  # face) say where that surface really is ...
  surface_flatness: 0.005         # m: ... when they lie this close to one plane (robust σ; a seen face's points
                                  # spread 1-2 mm in simulation, objects standing near a declared place 14-24 mm)
