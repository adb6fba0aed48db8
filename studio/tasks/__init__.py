"""Tasks: virtual kinematic chains, constraint-controllers and trajectory generators."""
