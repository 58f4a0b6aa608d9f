# Matching (cavebank.matching): H_red, the kernel, ranking and how the work is cut.
reduction:
  # The classification task whose predicted class restricts the types of H_red: a
  # predicted ARC letter stands for all its types, a cat17 category for its types.
  # Events the classifier left unclassified match every type (a wildcard). Chosen on the
  # validation split of the two-year default world (4,152 events; CavePerception's
  # weighted F1 type / cat17 / ARC, the best validation trials in `cavebank report`'s
  # figures.json): cat17 0.348 / 0.814 / 0.853; arc 0.333 / 0.821 / 0.845. A cat17
  # category spans up to three ARC letters, so the matching can move the ARC answer, and
  # the true type is outside H_red less often (test split, figures.json
  # hred_lacks_truth: 10.4 % against 14.4 %).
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
