"""The `shelfpick` command line."""
