"""Collision avoidance: the scene's geometry on coal and distance constraints between
robot links and objects, other robots or the robot itself (docs/collisions.md)."""
