# The cold start (cavebank coldstart): the type answer of the two-year default world's test
# days by days of labelled history before them. The bank is the catalog's prior geometry
# (fitted on no labels: a new site's), matched motion-only by sdist (catalog/match-motion.yaml;
# the signal score's re-ranking would add about 20 min to the 5 of the matching), so at 0
# days the bank alone answers and nothing has read a label.
pipeline: catalog/pipelines/default-calibrated.yaml
matches: data/default-calibrated/matches-motion-prior
days: [0, 7, 30, 90, 365]
data: data/coldstart/default
