# The whole pipeline on a check world (catalog/worlds/check-mix.yaml) and the default bank.
name: check-mix
space: catalog/spaces/default.yaml
world: catalog/worlds/check-mix.yaml
data: data/check-mix
match: catalog/match.yaml
probabilistic_match: catalog/match-probabilistic.yaml
motion_match: catalog/match-motion.yaml
inbox: null
# one bank for every world of the default space (built by make two-year)
bank: data/default/bank.zarr
