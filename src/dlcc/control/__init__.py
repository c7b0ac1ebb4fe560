"""Desired motions, motor limits (Eqs. 22-23) and the feedback-linearization law (Eqs. 16, 19)."""
