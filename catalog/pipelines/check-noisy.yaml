# The whole pipeline on a check world (catalog/worlds/check-noisy.yaml), nothing tuned on it:
# its own calibration (catalog/calibrate.yaml) after training, its own bank built from it,
# both matchings re-ranked by the signal score, as catalog/pipelines/default-calibrated.yaml.
name: check-noisy
space: catalog/spaces/default.yaml
world: catalog/worlds/check-noisy.yaml
data: data/check-noisy
match: catalog/match-signal.yaml
motion_match: catalog/match-motion-signal.yaml
calibrate: catalog/calibrate.yaml
inbox: null
