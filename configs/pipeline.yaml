# The closed loop (issue 5): retrieve, robust and eval.
cameras: [fixed]                  # the views sim-camera perception renders and fuses (fixed, wrist)
grasp_sigma_k: 2.0                # the fingers open this many pose_sigma wider on each side of a perceived object ...
grasp_sigma_fallback: [0.5, 0.0]  # ... or, where no grasp has room for that, these shares of it (widest first)
replans: 2                        # a plan-once algorithm whose next removal finds no grasp where the objects now
                                  # stand (earlier removals nudged them) plans again from there, at most this often;
                                  # 0: the paper's plan once (the online ones decide on every look anyway)
noise:                            # the noise perception mode: Gaussian errors on the true scene
  xy: 0.005                       # m, on x and on y
  yaw: 0.05                       # rad (about 3°)
  size: 0.003                     # m, on each box side and on height; half this on a radius
  min_size: 0.01                  # m: no side shrinks below this
robust:
  sigma_levels: [2.0, 1.0]        # footprints grown by this many pose_sigma when planning, widest
                                  # first; the first level whose optimum is short enough is the plan
  max_extra_removals: 0           # a margin may cost this many removals beyond the plain optimum
  min_clearance: 0.002            # m: grown at least this much even when pose_sigma is small
  grip_extent_k: 0.5              # grip widths planned this many extent σ wider first (a face seen 72 mm wide
                                  # with σ 2 cm may be past the 75 mm stroke); the widths as seen when no plan
                                  # with them fits within the same removals; 0: off
  grip_extra_removals: 0          # the wider grip widths may cost this many removals beyond those
  track_gate_k: 3.0               # each look fused with the earlier looks of an object within this many σ of them
                                  # (an object that stayed put); farther, it moved and its track starts again; 0: off
  max_looks: 3                    # perceptions tried before robust gives up on a step
  look_again_cameras: [fixed, fixed_right]  # sim-camera: the views a look after a failed perception renders
                                  # (a target hidden from one tripod may show from the other)
  drop_arm_margin: true           # when the arm's σ margin (sim.motion.sigma_margin_k) leaves no plan, or only
                                  # one removing more than the model's optimum, plan the same perception without
                                  # it, and act on that plan if it removes fewer
  extent_doubt_k: 2.0             # with no plan at all, plan again with every grip width this many
                                  # extent σ narrower (an object seen just too wide may fit); 0: off
  yaw_doubt_k: 2.0                # ... and a direction reachable when it is so with the object turned by up to
                                  # this many yaw σ either way (a cup seen 4° turned lost its 4 directions); 0: off
