# H_red from the motion only, re-ranked by the signal score (cavebank.overlap): in
# each bank block the 64 hypotheses nearest the event by sdist get the continuous Dice
# distance of the held deviations (the event's and the bank's, coded by cavebank.codes).
# sdist alone rewards nearly empty simulations; the signal score does not (measured in
# docs/measurements.md, "Fidelity at the true motion"). Needs a bank in nT (a space with
# a reporting section) and an events store that holds deviations (inverse version 2).
base: match-motion.yaml
rerank:
  score: signal
  candidates: 64
