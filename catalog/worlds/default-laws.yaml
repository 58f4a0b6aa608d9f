# The default world's physics with every type at the world's own laws: each type's
# drawn tyre, moment factors, engine placement and gear (cavebank.world.geometry's
# DRAW_GROUPS) held at their centre. Not a world to generate an archive from: its use is
# `cavebank fidelity --world catalog/worlds/default-laws.yaml` on the default world's
# events, the ceiling of a forward model that knows every law of the world and no type's
# own draw (docs/measurements.md).
base: default.yaml
name: default-laws
geometry:
  drawn:
    held: [tyre, moment, engines, gear]
