# Probabilistic hypothesis reduction: H_red from the classifier's most probable classes
# until their probability reaches 0.9, instead of its single answer.
base: match.yaml
reduction:
  probability_mass: 0.9
