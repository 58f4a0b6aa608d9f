# A check world nothing was tuned on: the default world's physics and traffic, 120 days
# of another seed (CavePerception's ordering against phi(E) must hold here too).
base: default.yaml
name: check-seed
start_date: 2024-03-01
days: 120
seed: 424242
