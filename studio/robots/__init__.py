"""Robot models: the catalogue of example-robot-data, URDF reading and checks, uploads."""
