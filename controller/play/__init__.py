"""The realtime loop and everything one tick uses: run config, bus target, slew, safety, recorder, status.

May import transmission, fit, motion, model, config, formats and bus; never calibration, rehab or commands."""
