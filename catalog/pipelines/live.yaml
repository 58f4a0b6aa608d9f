# A pipeline the live path runs on (cavebank live, make serve CONFIG=this file, and
# benchmarks/bench_live.py): the demo world's four days of the default world's traffic,
# trained and combined as `make run` does, but matched against a full-size bank held in
# memory: the coarse space's 107,360 hypotheses (catalog/spaces/coarse.yaml; 1.4 GB
# loaded), on which the live path's latency was measured. The default space's bank is four
# times the size.
name: live
space: catalog/spaces/coarse.yaml
world: catalog/worlds/demo.yaml
data: data/live
match: catalog/match.yaml
# each sensor's baseline from the day before: what the live path can know (cavebank live)
inverse: catalog/inverse-live.yaml
# the live path and the nightly import read the gateway's files here
inbox: data/live/inbox
