# The two-year default world with the forward model fitted on its own archive: the
# calibration (catalog/calibrate.yaml) after training, the bank built from it, and both
# matchings re-ranked by the signal score. Its own data folder: a calibrated bank
# belongs to the site whose archive fitted it.
name: default-calibrated
space: catalog/spaces/default.yaml
world: catalog/worlds/default.yaml
data: data/default-calibrated
match: catalog/match-signal.yaml
motion_match: catalog/match-motion-signal.yaml
calibrate: catalog/calibrate.yaml
inbox: null
