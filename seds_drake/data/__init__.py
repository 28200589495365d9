"""Demonstration data: records, loaders of the public sets, the synthetic set, pre-processing."""

from seds_drake.data.bag import load_bag
from seds_drake.data.csv_files import load_csv
from seds_drake.data.demonstration import (
    Dataset,
    Demonstration,
    as_demonstrations,
    convert_units,
    record_task,
)
from seds_drake.data.joints import ForwardKinematics, load_joint_log
from seds_drake.data.loaders import LASA_SHAPES, load_lasa, load_lpvds_3d, load_pos_ori
from seds_drake.data.npz_files import load_npz
from seds_drake.data.preprocess import (
    DroppedSamplesWarning,
    NotAtRestWarning,
    preprocess,
    thresholds_for_units,
)
from seds_drake.data.spec import SPEC_FORMS, load_demonstrations, load_training_data
from seds_drake.data.synthetic import synthetic_reaching

__all__ = [
    "Dataset",
    "Demonstration",
    "DroppedSamplesWarning",
    "ForwardKinematics",
    "LASA_SHAPES",
    "NotAtRestWarning",
    "SPEC_FORMS",
    "as_demonstrations",
    "convert_units",
    "load_bag",
    "load_csv",
    "load_demonstrations",
    "load_joint_log",
    "load_lasa",
    "load_lpvds_3d",
    "load_npz",
    "load_pos_ori",
    "load_training_data",
    "preprocess",
    "record_task",
    "synthetic_reaching",
    "thresholds_for_units",
]
