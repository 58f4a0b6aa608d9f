# The default space with every type also simulated in a second shape (the bank's `shape`
# axis): its wheels e^-0.2 of the laws' gear height (18 % lower) and its tyres e^-0.2 of
# the rules' width (its bogies 18 % narrower), the shape the ranking chooses most often
# (cavebank.calibrate.choice). A type's distance is its nearer shape's.
# 244 types x 2 shapes x 2 directions x 11 speeds x 5 angles x 4 offsets = 214,720
# hypotheses.
base: default.yaml
name: shapes
shape_variants:
  - [-0.2, -0.2, 0.0]
