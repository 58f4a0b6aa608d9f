# H_red cut by phi(E)'s cat17 (catalog/match.yaml), re-ranked by the signal score
# (cavebank.overlap): in each bank block the 64 hypotheses nearest the event by
# sdist get the continuous Dice distance of the held deviations. Needs a bank in nT (a
# space with a reporting section) and an events store that holds deviations.
base: match.yaml
rerank:
  score: signal
  candidates: 64
