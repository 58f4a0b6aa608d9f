# Matching (cavebank.matching): H_red, the kernel, ranking and how the work is cut.
reduction:
  # The classification task whose predicted class restricts the types of H_red: a
  # predicted ARC letter stands for all its types, a cat17 category for its types.
  # Events the classifier left unclassified match every type (a wildcard). cat17 is the
  # paper's cut. On the validation split of the two-year default world (world version 2,
  # 4,555 events, `make two-year-calibrated`'s phi(E)), phi(E)'s cat17 is wrong for 15.4 %
  # of the events and its ARC letter for 13.9 %: a cut by ARC would lose the true type
  # less often, though a letter holds more types (a cat17 category spans up to three
  # letters, so there the matching can move the ARC answer). Which cut gives the better
  # CavePerception on that validation split has not been measured on world version 2
  # (it takes a matching of each, 25 min on 2 cores); the paper's cut stays.
  category: cat17
  # Probabilistic reduction (beyond the paper, its future work): null uses the class the
  # classifier names; a mass p in (0, 1] takes its most probable classes until their
  # probability reaches p.
  probability_mass: null
  speed_tolerance_mps: 1.0   # bank speeds within this of the estimate (1 m/s grid)
  angle_tolerance_deg: 2.0   # bank angles within this of the estimate (2 degree grid)
kernel: runs                 # runs | bits | torch (cavebank.match.sdist_many)
# The bus lines whose sensors the distance counts (null: all). The paper: "the along line
# estimates the motion, the perpendicular line sees the gear and engine footprint that
# classifies"; the along line's cells mostly record the speed profile (an acceleration
# of 0.1 m/s^2 over its 68 m shifts its last cells by metres), which no type explains
# better than another. Rows stay as they are, so the footprint keeps its time against
# the whole event. Measured with `cavebank fidelity` (README, "Forward-model fidelity").
lines: [perpendicular]
min_overlap_rows: null       # null: the paper's full-length diagonals; N: partial matching
top_k: 10
# Work units: events of days_per_batch consecutive days (fixed calendar windows from
# 1970-01-01, so appended days only reopen the last window) x bank_block_chunks chunks of
# the bank.
days_per_batch: 28
bank_block_chunks: 16
