"""Scenarios, the closed loop (compiled and Python twin, MuJoCo plant), sensors, metrics,
constraints."""
