"""Reports: Table 1, group ranks and forward-model fidelity.

Reads the identification stores and fits nothing (:mod:`.table`); draws figures
(:mod:`.plots`); measures the forward model against labelled events at their true motion
(:mod:`.fidelity`). May import every stage.
"""
