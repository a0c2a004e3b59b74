"""Project configuration files (YAML), shipped as package data so an installed copy finds them."""
