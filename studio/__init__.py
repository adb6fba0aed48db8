"""iTaSC Studio engine: instantaneous Task Specification using Constraints, in Python."""

__version__ = "0.1.0"
