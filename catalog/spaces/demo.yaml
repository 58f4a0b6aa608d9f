# A small H0 for `make run`: ten common types and two vehicles on a coarse grid
# (12 x 2 x 3 x 3 x 3 = 648 hypotheses).
name: demo
layout: paper
objects:
  types: [A320, B738, A321, CRJ9, E75L, DH8D, AT76, B77W, B789, A388]
  vehicles: [TUG, BUS]
directions: [1, -1]
speeds_mps: [3, 5, 8]
angles_deg: [-2, 0, 2]
offsets_m: [-1, 0, 1]
start_position_m: 120
detection_range_m: 1.2
noise_level: 0.05
dt_s: 0.1
seed: 7
chunk_size: 64
