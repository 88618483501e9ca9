# The ideal world of the thesis: no wind, no drag, the nominal airframe, exact state and
# ranges, no delay. Every field at its default; the simulator runs the arithmetic it ran
# before disturbances existed.
name: ideal
