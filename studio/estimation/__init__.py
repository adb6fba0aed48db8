"""Geometric uncertainty and its estimation: uncertainty coordinates ``χu`` on objects, an
extended Kalman filter, measurement models (docs/estimation.md)."""
