"""Removal planners, each judged by the one graspability model."""
