# The default space at twice its speed and offset steps: 244 types x 2 directions x
# 11 speeds x 5 angles x 4 offsets = 107,360 hypotheses, a bank a quarter the size and a
# matching about a quarter the cost. It was the default until the grid loss was measured
# (catalog/spaces/default.yaml); the two-year figures of docs/measurements.md were
# measured on it, and the live path holds it in memory (catalog/pipelines/live.yaml).
base: default.yaml
name: coarse
# No towed aircraft: the live path's bank stays the size it was measured at.
towed: null
speeds_mps: {start: 2, stop: 12, step: 1}
offsets_m: [-1.5, -0.5, 0.5, 1.5]
