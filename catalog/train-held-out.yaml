# catalog/train.yaml with 20 types held out of every fit (cavebank train --settings): drawn
# with seed 0 across the ARC letters, none among the 10 most frequent training types.
# Their training and validation events are set apart; their test events stay, so the
# report's "Held-out types" section says what the bank names where no classifier can.
base: train.yaml
held_out_types: {count: 20, seed: 0}
