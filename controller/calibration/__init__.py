"""The calibration procedure: drive each servo to its stops and write the calibration file; and
tensioning, the servos held at a low current while their tendons are tightened.

May import play, transmission, model, config, formats and bus; never rehab or commands."""
