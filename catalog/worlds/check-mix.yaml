# A check world nothing was tuned on: another traffic mix, a flatter type prior (every
# type weighs at least 3,000 US IFR operations instead of 300: rare types ten times more
# frequent), busier days (60-120 movements) and more close pairs, 120 days of another seed.
base: default.yaml
name: check-mix
start_date: 2024-03-01
days: 120
seed: 626262
traffic:
  movements_per_day: {min: 60, max: 120}
  rare_type_floor_operations: 3000
  close_pair_share: 0.10
