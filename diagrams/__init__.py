"""Diagram builders and experiment scenarios. Installed as :mod:`seds_drake.diagrams`."""
