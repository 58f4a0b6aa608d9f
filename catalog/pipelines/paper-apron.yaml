# The whole pipeline on the paper's traffic condition (catalog/worlds/paper-apron.yaml,
# two years as the default world) and the default bank.
name: paper-apron
space: catalog/spaces/default.yaml
world: catalog/worlds/paper-apron.yaml
data: data/paper-apron
match: catalog/match.yaml
probabilistic_match: catalog/match-probabilistic.yaml
motion_match: catalog/match-motion.yaml
inbox: null
# one bank for every world of the default space (built by make two-year)
bank: data/default/bank.zarr
