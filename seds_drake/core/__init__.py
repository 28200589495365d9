"""Foundations shared by every layer: input validation, constants, model files, provenance, JSON

output.
"""
