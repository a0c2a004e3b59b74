# The cell: the shelf, the robot's base and the drop-off, in the shelf frame (docs/cell.md).
# Metres and degrees. The shelf frame: x along the shelf front, y into the shelf, z up from the
# board's top surface (z = 0). These defaults are the simulated shelf; a file of this shape
# describes your own (`--cell FILE`, every key given).
workspace:                        # the planar area objects stand in
  x: [-0.3, 0.3]
  y: [0.0, 0.4]                   # y = 0: the shelf's front edge
shelf:
  board_thickness: 0.02           # the board the objects stand on (and the top board)
  clear_height: 0.38              # board top to the top board's underside: too low for any overhead grasp
                                  # (a 0.2 m object + 0.156 m gripper + wrist), room for the elbow
walls:                            # inner faces of the side and back walls (the scene format's workspace.walls),
  left: -0.38                     # or `walls: none` for an open table. 8 cm beside the workspace: the fingers
  right: 0.38                     # need room beside an object at the edge
  back: 0.43                      # 3 cm behind the workspace's back edge
  thickness: 0.02
robot:                            # the arm's base frame (camera.frame_ids.base, panda_link0 on a Panda)
  base: [0.0, -0.3]               # x, y of its origin (a scene's robot.base)
  height: 0.0                     # its origin above the board's top (negative: the base stands lower)
  yaw_deg: 90.0                   # its x axis turned from the shelf's x: the arm faces the shelf along +y
drop_off:                         # the tub removed obstacles are put down in, beside the shelf
  x: 0.7                          # centre of its floor
  y: -0.3
  z: -0.02                        # its floor's underside, above the board's top (here level with the board's underside)
  size: [0.40, 0.40, 0.05]        # inner x, y and wall height
  wall: 0.01                      # thickness of its floor and walls
