# The paper's traffic condition: a hub apron where only ARC C, D and E jets were seen.
# The paper's Random row (the majority-class predictor: weighted recall = the majority
# class's share, weighted precision = its square) gives the majority shares of its
# events: ARC 0.70 (0.49 = 0.70^2), cat17 0.59 (0.35 = 0.59^2), type 0.21 (0.05 = 0.21^2).
# Here: jets only, ARC C 70 % (the majority letter), D and E the rest (the paper gives
# no split; a hub's long-haul fleet is mostly ARC E: B777, B787, A330, A350), and a hub
# carrier flying the A320 on 21 % of the movements. Within each letter the types follow
# the default prior, with every type at least 100,000 US IFR operations (a hub's other
# carriers fly a more even mix than the US totals). Expected majority shares of the
# movements (cavebank.world.traffic.type_weights): ARC 0.700, cat17 0.568, type 0.210.
# The labelled events measure them (docs/measurements.md): with the US prior's floor
# (300) cat17 came out at 0.622 on 540 events of 14 days, against 0.601 expected. Single
# movements of the large category are labelled events more often. Everything else is the
# default world.
base: default.yaml
name: paper-apron
traffic:
  aircraft_engine_classes: [Jet]
  arc_share: {C: 0.70, D: 0.10, E: 0.20}
  type_share: {A320: 0.21}
  rare_type_floor_operations: 100000
