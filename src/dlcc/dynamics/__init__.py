"""Rigid-body kinematics and dynamics on Pinocchio: FK, Jacobian, M, C, G, RNEA, ABA; IK; the
Robot."""
