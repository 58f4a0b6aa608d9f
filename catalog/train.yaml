# Training the classifiers of phi(E) (cavebank.training). Small, budgeted searches on the
# validation split (weighted F1), then a fit on the training split and Table 1 on the test.
split: {train_share: 0.6, val_share: 0.15}   # by day: earliest train, then val, then test
min_type_count: 20       # types with fewer training events are "Unknown"
confidence_threshold: 0.5   # below: "unclassified" (scenarios iii and iv)
seed: 0
search:
  random: [{}]
  rf:
    - {n_estimators: 200, max_depth: null}
    - {n_estimators: 200, max_depth: 16}
  xgboost:
    - {max_depth: 4, learning_rate: 0.15, n_estimators: 150}
    - {max_depth: 6, learning_rate: 0.1, n_estimators: 200}
  # 48 tokens of d_model 32 cost 0.7 ms per event and epoch here (64 tokens: 1.0 ms), so
  # one candidate of 15 epochs (search on 4000 + fit on ~16.5k events) is ~3.7 min a task;
  # epochs pay most (type F1 on 5k events: 6 epochs 0.36, 10: 0.44, 16 at 64 tokens: 0.51)
  transformer:
    - {d_model: 32, n_layers: 2, max_len: 48, epochs: 15, lr: 0.003}
# the search fits on at most this many training events per candidate (budget)
search_max_train: 4000
