"""A project's ``collisions:`` section → the application's collision pairs."""

from __future__ import annotations

from studio.application import Application, ConfigurationError
from studio.collision.pairs import CollisionPair
from studio.project.schema import CollisionsSpec


def add_collision_pairs(app: Application, spec: CollisionsSpec) -> None:
    """Declare the section's pairs on ``app`` (before ``configure()``).

    Raises:
        ConfigurationError: a pair with out-of-range distances or a duplicate name.
    """
    app.collisions.max_rows = spec.max_rows
    for pair in spec.pairs:
        try:
            app.collisions.add_pair(
                CollisionPair(
                    pair.name, pair.body1, pair.body2, link1=pair.link1, link2=pair.link2,
                    d_s=pair.d_s, d_i=pair.d_i, priority=pair.priority, xi=pair.xi,
                    allow=[tuple(couple) for couple in pair.allow],  # type: ignore[misc]
                )
            )
        except ValueError as error:
            raise ConfigurationError(str(error)) from error
