# Probabilistic hypothesis reduction: H_red from the classifier's most probable classes
# until their probability reaches 0.9, instead of its single answer.
base: match.yaml
reduction:
  # With the probability mass the ARC letters did better on the validation split of the
  # two-year world of world version 1 than the cat17 categories (F1 type / cat17 / ARC,
  # the best validation trials in `cavebank report`'s figures.json: 0.349 / 0.826 / 0.851
  # against 0.349 / 0.825 / 0.847); not measured again on world version 2.
  category: arc
  probability_mass: 0.9
