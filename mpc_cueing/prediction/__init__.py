"""Predictors of the reference over the MPC's horizon from what a simulator knows at run time:
the vehicle's state and the driver's inputs (:mod:`.vehicle`), and the laps driven before
(:mod:`.lap`)."""
