# H_red cut by the classifier's ARC letter instead of its cat17 category: for banks of a
# few types (the demo bank's ten), which cover the letters of the traffic but not its
# categories, so that a predicted category without a simulated type does not leave H_red
# empty. The default bank of every catalog type uses match.yaml (the cat17 cut).
base: match.yaml
reduction:
  category: arc
