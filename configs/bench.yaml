# Planner benchmark defaults (shelfpick bench planners).
n: [7, 10, 13, 16]
instances: 30
seed: 0
algorithms: [local, global, global-heuristic, optimal, vfh2019, graph2021]
time_quantile: 0.95
sim:                    # shelfpick bench sim
  n: [7, 10]
  instances: 30
  algorithms: [local, optimal]
motion:                 # shelfpick bench motion: motion planning's cost in each motion world (issue 20)
  grasp_n: 10           # one grasp planned per object of an N = 10 scene
  plan_n: [7, 16]       # plan --motion --algo global at these N
  instances: 30
  worlds: [pybullet, pinocchio]
perception:             # shelfpick bench perception
  n: [5, 8, 10]
  instances: 30
  cameras: [fixed, fixed_right]   # the views recorded and fused per scene, in order (both tripods)
  min_visible: 0.3      # recall counts objects the camera sees at least this much of (vs. seen alone)
  match_distance: 0.03  # m: a detection farther than this from its object's true centre is a miss
  height_off: 0.02      # m: a matched fit's height this far off fitted only part of the object (a stripe, a label)
  cup_yaw_off: 10.0     # degrees: a cup perceived as a cup with its handle this far off its true direction
retrieve:               # shelfpick bench retrieve: closed-loop episodes timed one at a time
  n: 8
  seeds: [1, 2, 3, 4, 5]  # scene seeds, as `shelfpick scene generate --seed`
  algorithm: robust
  perception: sim-camera
  wall_target_s: 90     # issue 5: one N = 8 sim-camera episode within 90 s on 2 cores
twin:                   # shelfpick bench twin: run --execute on the scenes bench perception records
  n: [8]
  instances: 30
  algorithm: robust
eval:                   # shelfpick eval (closed loop)
  n: [5, 8]
  instances: 30
  algorithms: [local, global, optimal, robust]
  perception: noise
  confidence: 0.95      # of the Wilson interval given with every success rate
fits:                   # shelfpick bench fits: time per shape fit on one ray-cast view each
  repeats: 7            # timed runs per fit, after one untimed warm-up; min and median reported
  points: 3000          # points drawn from each view (a few thousand is what perception fits)
  seed: 14              # of the depth noise and the draw
  pixel_step: 1.0       # pixels of the simulated camera between rays (1: a ray through every pixel)
  camera: [0.0, -0.42, 0.36]   # m, in front of the shelf and above the objects
  views:
    box: {shape: box, x: 0.0, y: 0.18, yaw: 0.5, a: 0.10, b: 0.06, h: 0.16}
    cylinder: {shape: cylinder, x: 0.0, y: 0.15, yaw: 0.0, r: 0.035, h: 0.2}
    cup: {shape: cup, x: 0.0, y: 0.15, yaw: -1.0, r: 0.035, h: 0.12, hl: 0.025, hw: 0.01}
