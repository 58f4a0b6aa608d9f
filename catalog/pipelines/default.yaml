# The full run: the default bank (544,320 hypotheses, the towed aircraft among them) and
# the two-year default world.
name: default
space: catalog/spaces/default.yaml
world: catalog/worlds/default.yaml
data: data/default
match: catalog/match.yaml
probabilistic_match: catalog/match-probabilistic.yaml
# H_red from the motion only (every type): the group ranks of the matching itself
motion_match: catalog/match-motion.yaml
inbox: null
