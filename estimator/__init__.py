"""The flight computer's state estimators (never imports `sim`)."""
