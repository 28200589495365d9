"""Demonstration data: records, loaders of the public sets, the synthetic set, pre-processing."""

from seds_drake.data.demonstration import Dataset, Demonstration, as_demonstrations
from seds_drake.data.loaders import LASA_SHAPES, load_lasa, load_lpvds_3d, load_pos_ori
from seds_drake.data.preprocess import (
    DroppedSamplesWarning,
    NotAtRestWarning,
    preprocess,
    thresholds_for_units,
)
from seds_drake.data.spec import load_training_data
from seds_drake.data.synthetic import synthetic_reaching

__all__ = [
    "Dataset",
    "Demonstration",
    "DroppedSamplesWarning",
    "LASA_SHAPES",
    "NotAtRestWarning",
    "as_demonstrations",
    "load_lasa",
    "load_lpvds_3d",
    "load_pos_ori",
    "load_training_data",
    "preprocess",
    "synthetic_reaching",
    "thresholds_for_units",
]
