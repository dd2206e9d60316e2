"""Synthetic data with known truth: the default fleet and the default IMU recordings."""
