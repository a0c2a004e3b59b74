# The planar graspability model (graspability spec, "Frame and bins", "Reachable directions").
sector_deg: 45          # half-width of the workspace sector around the robot direction
bin_deg: 1              # histogram bin width; 2*sector_deg must be a whole number of bins
box_face_dev_deg: 7.5   # a box is gripped within this angle of one of its face normals
cup_half_deg: 30        # a cup is gripped within this angle of the side opposite its handle
footprint: polygon      # polygon (exact shapes) | circle (the paper's circumscribed circles)
geometry_eps: 1.0e-9    # m; overlaps thinner than this count as touching, which never blocks
angle_eps_deg: 1.0e-9   # angular limits (box faces, cup side) are inclusive up to this rounding
