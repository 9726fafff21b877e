"""Physics and 3D: the hand as a MuJoCo model (the exported MJCF), the posed scene, the browser view
and the offline video (docs/physics.md).

Ranked beside calibration, rehab and live: it may import play and below, and bus. It is one of the
two places of the controller that may import firmware_sim (docs/architecture.md, "The boundary
with firmware_sim"): ``controller.physics.mjcf`` uses firmware_sim's MJCF generator and plant
constants, every other module here goes through it.
"""
