"""The hand model: geometry, the chord kinematics (eq. 3), piecewise tables, constraints, poses.

May import config and formats (and errors, names); never motion, fit, transmission, play or above."""
