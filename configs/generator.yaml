# Random instances as in the paper (Sec. IV-A2): objects on the cell's workspace (configs/cell.yaml,
# 0.6 x 0.4 m), cylinders, cups and boxes, the target a box; no overlaps and a minimum gap between
# footprints. The robot stands at the cell's robot base.
gap: 0.005              # m, smallest distance between two footprints
placement_tries: 200    # random positions tried per object before the attempt restarts
max_attempts: 2000      # whole-scene attempts before generation fails with an error
max_fill: 0.5           # refuse at once when the footprints would cover more of the shelf than this
require_reachable: true # re-draw a pose whose object the gripper could hold from no direction clear of the
                        # shelf's walls (false: such objects may stand, e.g. to test wall-blocked scenes)
require_solvable: true  # keep only scenes with a valid plan (checked with the exact solver)
shape_weights: {cylinder: 0.4, cup: 0.2, box: 0.4}
# Heights start at 10 cm: a horizontal side grasp by the Panda needs its pads about 8.5 cm up
# (configs/sim.yaml grasp.min_height), so shorter objects could not be picked in simulation.
cylinder:
  radius: [0.02, 0.035]
  height: [0.10, 0.20]
cup:
  radius: [0.03, 0.036]
  height: [0.10, 0.12]
  handle_length: [0.02, 0.03]
  handle_width: [0.008, 0.012]
box:
  size_a: [0.04, 0.12]
  size_b: [0.03, 0.07]
  height: [0.10, 0.20]
target:
  size_a: [0.05, 0.10]
  size_b: [0.04, 0.065]
  height: [0.10, 0.20]
