# The whole pipeline on a check world (catalog/worlds/check-mix.yaml), nothing tuned on it:
# its own calibration (catalog/calibrate.yaml) after training, its own bank built from it,
# both matchings re-ranked by the signal score, as catalog/pipelines/default-calibrated.yaml.
name: check-mix
space: catalog/spaces/default.yaml
world: catalog/worlds/check-mix.yaml
data: data/check-mix
match: catalog/match-signal.yaml
motion_match: catalog/match-motion-signal.yaml
calibrate: catalog/calibrate.yaml
inbox: null
