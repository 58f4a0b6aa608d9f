# Inverse modeling that the live path can repeat reading by reading (cavebank live): the
# default settings, with each sensor's baseline taken from the day before (known when a
# day starts) instead of the day itself (known only when it ends). On the default world's
# validation days the previous day's median keeps 99.5-99.7 % of the activations and moves
# the number of event segments by at most 1 % (docs/measurements.md, "The live path").
base: inverse.yaml
detection:
  baseline: previous_day
