"""Data and recipes: random scene generation as in the paper (Sec. IV-A2)."""
