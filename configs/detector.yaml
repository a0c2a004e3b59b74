# The learned detector (issue 17; docs/detector.md): its input, network, decoding, training data and training.
weights: null                     # a weights file (.pt); null: the weights shipped in the package
views: [fixed]                    # frame kinds the network was trained on (a bag's static camera); a frame from
                                  # another (the wrist camera, nearer and higher) is perceived by the geometric path
threads: 1                        # torch CPU threads at inference (set once per process; bench workers are processes)
input:
  stride: 4                       # the network sees every 4th pixel: 640 x 480 -> 160 x 120
  xy_centre: [0.0, 0.2]           # m: world x, y inputs are (v - centre) / xy_scale ...
  xy_scale: 0.3
  height_scale: 0.2               # m: ... heights above the board / this
net:
  width: 16                       # channels of the first level; doubled per level down, capped at 4x
  levels: 4                       # encoder levels (each halves the resolution: 1/8 at 4)
targets:
  offset_scale: 0.1               # m: centre votes (object centre - pixel) / this
  size_scale: 0.1                 # m: sizes (a, b, h; round: diameter twice, h) / this
decode:
  min_foreground: 0.5             # an object pixel's probability at least this
  vote_cell: 0.004                # m: the grid the centre votes are counted on
  vote_blur_cells: 1.5            # gaussian sigma of the vote smoothing, cells
  peak_radius: 0.025              # m: a peak is the highest within this (two centres are farther apart: core radii + gap)
  min_votes: 10.0                 # summed foreground probability of the low-resolution votes in a peak
  assign_radius: 0.04             # m: a pixel whose vote lands farther than this from every centre is no one's
  footprint_margin: 0.012         # m: an instance keeps the pixels within its predicted footprint grown by this ...
  handle_margin: 0.04             # ... a round one's by this (a cup's handle reaches 3 cm past its wall)
  handle_share: 0.9               # an instance is a cup's handle split off by the votes (perception/handle_join.py)
                                  # when this share of its points lie within the cup's radius + handle_margin, ...
  handle_attach: 0.01             # m: ... its nearest point within this of the cup's, its top no higher above ...
  handle_max_share: 0.5           # ... and its pixels at most this share of the cup's; 0: never joined
  handle_cup_prob: 0.3            # a round instance the network gives at least this cup probability may have a handle
                                  # (a cup whose handle the votes split off is often classed a cylinder); 1: cups only
  split_gap: 0.01                 # m: two instances of one view, one's centre inside the other's predicted footprint,
                                  # whose fitted points come this close and that fit one shape together no worse than
                                  # apart are one object the votes split (perception/split_join.py); 0: never joined
  split_fit_gain: 0.9             # ... and two touching ones whose union fits at most this times the better part's RMS,
                                  # whatever their footprints (a box's top split from its walls); 0: only by footprints
  min_pixels: 80                  # full-resolution pixels an instance needs (as segment.min_pixels)
  colour_bin: 0.03                # chromaticity bin of an instance's dominant colour (what the target rule compares)
  cup_confidence: 0.5             # hybrid: a round fit without a handle seen becomes a cup when the network is more
                                  # sure than this (1.0: never; on 30 flat scenes N = 8, 1.0 recognised 20 cups of 48
                                  # and 0.8 37, with the same 27 valid plans; on 30 printed ones, 0.8 36 of 47 and
                                  # 0.5 43, plans valid 28 both, the same K 27 against 28)
  class_confidence: 0.8           # hybrid: the network decides box against round when this sure
  handle_min_cup: 0.1             # hybrid: a handle the fit found is a neighbour's points or a print's edge when the
                                  # network's cup probability is below this (printed, 90 scenes N = 5/8/10: the 4
                                  # handles found below 0.1 were all on cans and boxes; the lowest on a cup was 0.16)
  sigma_xy: 0.004                 # m: the learned pose_sigma floor (the median centre error on validation)
  sigma_yaw: 0.1                  # rad
  sigma_extent: 0.005             # m
data:                             # shelfpick dataset generate
  n_objects: [5, 16]              # objects per generated scene, inclusive range
  mounts: [fixed, fixed_right]    # one frame per mount per scene
  eye_jitter: 0.03                # m, uniform per axis: the tripod's position
  target_jitter: 0.04             # m, uniform per axis: where it looks
  printed_fraction: 0.5           # share of scenes with printed objects (sim.appearance: printed)
  keep_main_colour_fraction: 0.5  # of those, share whose prints keep the object's palette colour as ground
  random_lighting_fraction: 0.5   # of those, share lit by a random light (sim.appearance.lighting.random)
  visibility_stride: 4            # visible fractions counted on every 4th pixel
  seed: 0
train:                            # shelfpick train detector
  epochs: 20
  batch: 16
  crop: [96, 128]                 # grid rows, columns of the random crop each batch trains on (of 120 x 160)
  mirror_fraction: 0.5            # share of frames mirrored about x = 0
  colour_gain: [0.7, 1.3]         # each colour channel scaled by a gain drawn from this range (after permuting them)
  lr: 0.005                       # peak learning rate (AdamW) ...
  warmup_fraction: 0.1            # ... reached linearly over this share of training, then cosine to zero
                                  # (of the steps, or of --time-limit when that comes first)
  weight_decay: 0.0001
  val_fraction: 0.1               # of the scenes (both views of a scene on one side)
  seed: 0
  threads: 2
  loss_foreground: 1.0
  loss_class: 1.0
  loss_offset: 2.0
  loss_yaw: 0.5
  loss_size: 1.0
validation:
  match_distance: 0.03            # m: a predicted centre this close to a true one is that object
  min_visible: 0.3                # recall over objects at least this visible in the frame
