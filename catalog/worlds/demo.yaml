# The demo world for `make run`: four days of the default world's traffic and physics
# (the temporal split of training needs at least three).
base: default.yaml
name: demo
start_date: 2025-06-02
days: 4
seed: 7
