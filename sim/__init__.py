"""tellsim's world: the rocket description, JSBSim truth, atmosphere and wind, scoring, the CLI.

The flight computer lives in `estimator/` and `airbrake/` and never imports this package.
"""
