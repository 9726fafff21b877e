"""The calibration procedure: drive each servo to its stops and write the calibration file.

May import play, transmission, model, config, formats and bus; never rehab or commands."""
