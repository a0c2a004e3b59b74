"""Planning stage: the graspability model and every removal planner."""
