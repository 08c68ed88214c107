"""Simulations: PyBullet robots, worlds, metrics, runs and reports."""
