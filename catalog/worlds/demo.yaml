# The demo world for `make run`: two days of the default world's traffic and physics.
base: default.yaml
name: demo
start_date: 2025-06-02
days: 2
seed: 7
