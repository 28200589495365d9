"""Drake LeafSystems: thin adapters between ports and the learning core's math.

Installed as :mod:`seds_drake.systems`.
"""
