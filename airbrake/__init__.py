"""The flight computer's apogee prediction and airbrake control (never imports `sim`)."""
