"""The live path: readings as they arrive in an inbox, detection carried across them
(:mod:`.stream`), each event identified once final with the bank held in memory
(:mod:`.identifier`), appended to the pipeline's identification store (``cavebank
live``, :mod:`.service`).

Imports the stages it runs (readings, inverse, classify, match, identify, with scene and
forward for the layout and the bank); never the synthetic world.
"""
