# The cold start (cavebank coldstart): the type answer of the two-year default world's test
# days by days of labelled history before them. The bank is the catalog's prior geometry
# (fitted on no labels: a new site's), matched motion-only by sdist (catalog/match-motion.yaml:
# 12 min 47 s beside a training, where the signal score took 25 min 49 s alone), so at 0
# days the bank alone answers and nothing has read a label.
pipeline: catalog/pipelines/default-calibrated.yaml
matches: data/default-calibrated/matches-motion-prior
days: [0, 7, 30, 90, 365]
data: data/coldstart/default
