"""shelfpick: retrieve a target object from a cluttered shelf with a side-grasping gripper."""

__version__ = "0.1.0"
