"""The scene: robots, objects, object frames."""
