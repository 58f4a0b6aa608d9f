# The whole pipeline on a check world (catalog/worlds/check-seed.yaml) and the default bank.
name: check-seed
space: catalog/spaces/default.yaml
world: catalog/worlds/check-seed.yaml
data: data/check-seed
match: catalog/match.yaml
probabilistic_match: catalog/match-probabilistic.yaml
motion_match: catalog/match-motion.yaml
inbox: null
# one bank for every world of the default space (built by make two-year)
bank: data/default/bank.zarr
