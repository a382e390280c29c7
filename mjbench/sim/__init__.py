"""Simulation: the leader, the controller dispatcher at the MuJoCo step, recording and metrics."""
