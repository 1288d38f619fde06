"""skin_viz: the stack's shape for RViz and Foxglove, and a Rerun browser view."""
