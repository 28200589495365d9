"""The control chain: ESP, Jacobian reference mapping with derivatives, and the whole reaching

controller as one tick.
"""
