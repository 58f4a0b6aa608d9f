# H_red from the motion only: every type at the estimated direction, speed and angle, the
# classifier unheard. The report's second view of the group ranks: with H_red cut by a
# class, that class's rank is decided by the classifier; here it is the matching's own.
base: match.yaml
reduction:
  category: null
  probability_mass: null
