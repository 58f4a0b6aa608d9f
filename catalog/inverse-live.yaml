# Inverse modeling that the live path can repeat reading by reading (cavebank live): the
# default settings, with each sensor's baseline taken from the day before (known when a
# day starts) instead of the day itself (known only when it ends). On the four days of
# catalog/pipelines/live.yaml (262 movements) it finds 259 events against 257, the same
# recall (0.996), precision 0.996 against 1, speed error 0.29 against 0.27 m/s
# (docs/measurements.md, "The live path").
base: inverse.yaml
detection:
  baseline: previous_day
