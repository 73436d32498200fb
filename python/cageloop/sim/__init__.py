"""Simulation: depth-camera scans and grasp-and-lift trials in MuJoCo, with their baselines."""
