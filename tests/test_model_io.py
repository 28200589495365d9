"""Model files: round trip, atomic writes and clear errors for bad files."""

from __future__ import annotations

import numpy as np
import pytest

from seds_drake.core.model_io import load_model, require_array, save_model


def test_round_trip_exact(tmp_path):
    a = np.random.default_rng(0).normal(size=(3, 4))
    p = save_model(tmp_path / "m.npz", "Thing", 1, {"a": a}, {"k": 3})
    version, arrays, meta = load_model(p, "Thing", {1})
    assert version == 1 and meta == {"k": 3}
    np.testing.assert_array_equal(arrays["a"], a)
    assert not list(tmp_path.glob("*.tmp"))


@pytest.mark.parametrize(
    "content, match",
    [
        (b"not a zip", "not a readable model file"),
        (b"", "not a readable model file"),
    ],
)
def test_garbage_file(tmp_path, content, match):
    p = tmp_path / "bad.npz"
    p.write_bytes(content)
    with pytest.raises(ValueError, match=match):
        load_model(p, "Thing", {1})


def test_wrong_kind_version_and_missing(tmp_path):
    p = save_model(tmp_path / "m.npz", "Thing", 2, {"a": np.zeros(2)})
    with pytest.raises(ValueError, match="not 'Other'"):
        load_model(p, "Other", {2})
    with pytest.raises(ValueError, match="format version 2"):
        load_model(p, "Thing", {1})
    with pytest.raises(FileNotFoundError):
        load_model(tmp_path / "nope.npz", "Thing", {1})


def test_plain_npz_and_pickled_content_rejected(tmp_path):
    p = tmp_path / "plain.npz"
    np.savez(p, a=np.zeros(3))
    with pytest.raises(ValueError, match="missing __format__"):
        load_model(p, "Thing", {1})
    q = tmp_path / "pickled.npz"
    np.savez(q, a=np.array([{"x": 1}], dtype=object))
    with pytest.raises(ValueError, match="not a readable model file"):
        load_model(q, "Thing", {1})


def test_require_array_checks(tmp_path):
    arrays = {"a": np.array([[1.0, np.nan]]), "b": np.zeros((2, 3))}
    with pytest.raises(ValueError, match="NaN"):
        require_array(arrays, "a", (1, 2), "f")
    with pytest.raises(ValueError, match=r"array 'b' must have shape \(3, n\), got \(2, 3\)"):
        require_array(arrays, "b", (3, None), "f")
    with pytest.raises(ValueError, match="missing"):
        require_array(arrays, "c", (1,), "f")
    assert require_array(arrays, "b", (2, None), "f").shape == (2, 3)


def _raw(path, **entries):
    """An .npz with exactly these entries (a model file's keys written by hand)."""
    np.savez(path, **entries)
    return path


def test_npy_file_named_npz(tmp_path):
    p = tmp_path / "array.npz"
    with open(p, "wb") as fh:
        np.save(fh, np.zeros(3))
    with pytest.raises(ValueError, match=r"array\.npz is a single \.npy array, not a model file"):
        load_model(p, "Thing", {1})


def test_version_must_be_an_integer(tmp_path):
    base = {"__format__": np.array("seds-drake-model"), "__kind__": np.array("Thing"),
            "__meta__": np.array("{}")}
    for version in (np.array(1.9), np.array(1.0), np.array("1"), np.array([1, 2])):
        p = _raw(tmp_path / "v.npz", __version__=version, **base)
        with pytest.raises(ValueError, match="format version must be an integer"):
            load_model(p, "Thing", {1})
    p = _raw(tmp_path / "v.npz", __version__=np.array(1), **base)
    assert load_model(p, "Thing", {1})[0] == 1


@pytest.mark.parametrize("meta", ["null", "[1, 2]", '"text"'])
def test_metadata_must_be_an_object(tmp_path, meta):
    p = _raw(tmp_path / "m.npz", __format__=np.array("seds-drake-model"),
             __kind__=np.array("Thing"), __version__=np.array(1), __meta__=np.array(meta))
    with pytest.raises(ValueError, match="metadata must be a JSON object"):
        load_model(p, "Thing", {1})


def test_require_array_rejects_complex_and_names_the_file():
    arrays = {"a": np.array([1.0 + 2.0j, 3.0])}
    with pytest.raises(ValueError, match=r"^f: array 'a' must be real"):
        require_array(arrays, "a", (2,), "f")
