"""The scene: what the method knows before anything moves.

Owns the object catalog (aircraft from the FAA Aircraft Characteristics Database, ground
vehicles) and their gear and engine parts (:mod:`.objects`, :mod:`.acd`), and the sensor
field's layout (:mod:`.field`). Imports nothing of the other stages.
"""
