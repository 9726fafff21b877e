"""From joint angles to servo ticks: the tendon-pulley mapping and the per-servo calibration file.

May import model, config and formats; never play, calibration, rehab or commands."""
