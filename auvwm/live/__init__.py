# Rule: the live drivers: daemon loops on the wall clock, and the local team launcher
# (compose parsing, localization, process supervision). Only here do auvwm daemons sleep.
"""Live team: daemons on a scaled wall clock and the ``auvwm team`` launcher."""
