# The tiny pipelines' training (tests/flows): catalog/train.yaml's split and vocabulary,
# one small candidate per model. The searches with several candidates are tested in
# tests/classify; here the flows only need phi(E) fitted, saved and used.
base: ../../catalog/train.yaml
search:
  random: [{}]
  rf: [{n_estimators: 50, max_depth: null}]
  xgboost: [{max_depth: 4, learning_rate: 0.3, n_estimators: 30}]
  transformer: [{d_model: 16, n_layers: 1, max_len: 48, epochs: 3, lr: 0.003}]
