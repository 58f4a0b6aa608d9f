# The embedded default of `make run`: the demo bank, four days of the demo world, every
# stage on a local Dask cluster and Prefect's temporary API. Paths are relative to the
# repository root.
name: demo
space: catalog/spaces/demo.yaml
world: catalog/worlds/demo.yaml
data: data/demo
match: catalog/match-arc.yaml
probabilistic_match: catalog/match-probabilistic.yaml
# H_red from the motion only (every type): the group ranks of the matching itself
motion_match: catalog/match-motion.yaml
# Nightly: readings files dropped here are imported; without an inbox the world's next
# day is generated (a synthetic world).
inbox: null
