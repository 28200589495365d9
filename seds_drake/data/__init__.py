"""Demonstration data: records, loaders for the public sets, the built-in synthetic set, pre-processing."""

from seds_drake.data.demonstration import Dataset, Demonstration

__all__ = ["Dataset", "Demonstration"]
