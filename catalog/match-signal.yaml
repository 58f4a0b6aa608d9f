# H_red cut by phi(E)'s cat17 (catalog/match.yaml), re-ranked by the signal score
# (cavebank.overlap): in each bank block the 64 hypotheses nearest the event by
# sdist get the continuous Dice distance of the held deviations. Needs a bank in nT (a
# space with a reporting section) and an events store that holds deviations.
base: match.yaml
rerank:
  score: signal
  candidates: 64
  # The speed prior: each re-ranked distance gains 0.15 x (v_h - v)^2, v the event's
  # estimated speed and v_h the hypothesis's (m/s), the Gaussian prior of the speed's
  # estimate in the score's units (cavebank.match.matching.speed_prior). Chosen on the
  # two-year default world's validation days (4,555 events) with the motion-only
  # distances of match version 2: the true type among the 3 nearest types 42.8 % without
  # it, 47.2 % at 0.074 and at 0.15, 46.9 % at 0.22, 46.6 % at 0.30; the same prior on the
  # angle lowered it at every weight (42.0-42.3 %). docs/measurements.md, "The speed prior".
  speed_weight: 0.15
