"""Outputs are written whole or not at all: a full disk (an injected ENOSPC) leaves the old file
intact and no temporary file; new files get the umask's mode; a symlink is written through."""

from __future__ import annotations

import errno
import json
import os
import stat

import numpy as np
import pytest

import seds_drake.core.files as files
from seds_drake.core.files import atomic_output, write_text, write_with
from seds_drake.core.jsonio import write_json

OLD = '{"old": "result", "intact": true}\n'


def _enospc(*_args, **_kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


@pytest.fixture
def old_file(tmp_path):
    path = tmp_path / "out" / "result.json"
    path.parent.mkdir()
    path.write_text(OLD)
    return path


def _left_alone(path):
    """The old file is whole and nothing else is in its folder."""
    assert path.read_text() == OLD
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name]


@pytest.fixture
def umask_022():
    old = os.umask(0o022)
    yield
    os.umask(old)


def _figure():
    from seds_drake.reporting.plotting import new_figure

    fig, axes = new_figure(1, 1, figsize=(2, 2))
    axes[0, 0].plot([0, 1], [1, 0])
    return fig


def _writers():
    """(name, writer(path)) for each kind of output the commands write."""
    from seds_drake.diagrams.report import write_metrics

    from seds_drake.core.model_io import save_model
    from seds_drake.reporting.plotting import save_figure

    return {
        "json": lambda p: write_json(p, {"new": np.inf}),
        "metrics": lambda p: write_metrics(p, {"new": 1.0}),
        "html": lambda p: write_text(p, "<html></html>"),
        "png": lambda p: save_figure(_figure(), p),
        "npz": lambda p: write_with(p, lambda fh: np.savez(fh, a=np.zeros(3))),
        "model": lambda p: save_model(p, "Thing", 1, {"a": np.zeros(2)}),
    }


@pytest.mark.parametrize("kind", list(_writers()))
def test_a_full_disk_at_fsync_leaves_the_old_file_whole(old_file, monkeypatch, kind):
    suffix = {"html": ".html", "png": ".png", "npz": ".npz", "model": ".npz"}.get(kind, ".json")
    path = old_file.with_suffix(suffix)
    old_file.rename(path)
    monkeypatch.setattr(files.os, "fsync", _enospc)
    with pytest.raises(OSError) as err:
        _writers()[kind](path)
    assert err.value.errno == errno.ENOSPC
    _left_alone(path)


def test_a_full_disk_in_mid_write_leaves_the_old_file_whole(old_file):
    def half(fh):
        fh.write(b'{"new": ')
        _enospc()

    with pytest.raises(OSError, match="No space"):
        write_with(old_file, half)
    _left_alone(old_file)


def test_a_kill_in_mid_write_leaves_the_old_file_whole(old_file):
    with pytest.raises(KeyboardInterrupt), atomic_output(old_file) as fh:
        fh.write(b"partial")
        raise KeyboardInterrupt
    _left_alone(old_file)


def test_a_failed_rename_leaves_no_temporary_file(old_file, monkeypatch):
    monkeypatch.setattr(files.os, "replace", _enospc)
    with pytest.raises(OSError):
        write_json(old_file, {"new": 1})
    _left_alone(old_file)


def test_the_full_disk_of_a_picture_leaves_no_empty_png(tmp_path, monkeypatch):
    from seds_drake.reporting.plotting import save_figure

    path = tmp_path / "p.png"
    monkeypatch.setattr(files.os, "fsync", _enospc)
    with pytest.raises(OSError):
        save_figure(_figure(), path)
    assert list(tmp_path.iterdir()) == []


def test_a_full_disk_through_a_command_keeps_the_old_summary(tmp_path, monkeypatch):
    """`random-starts` on a full disk: the old summary stays whole (the new one goes elsewhere)."""
    import seds_drake.diagrams.studies as studies

    from seds_drake.cli import main
    from seds_drake.ds.seds import random_stable_seds
    from seds_drake.studies.random_start_records import RandomStartRun, RandomStartSummary

    model = random_stable_seds(3, 3, np.random.default_rng(0)).save(tmp_path / "m.npz")
    run = RandomStartRun(index=0, status="converged", reason=None, stopped_by_limit=False,
                         start_offset_m=[0.1, 0.0, 0.0], q0=[0.0] * 5, draws=1,
                         final_error_m=1e-3, convergence_time_s=1.0)
    monkeypatch.setattr(studies, "random_start_study", lambda *a, **k: RandomStartSummary.of([run]))
    out = tmp_path / "rs.json"
    out.write_text(OLD)
    real_fsync = os.fsync

    def full_here(fd):
        # The disk of tmp_path is full; the temporary folder the fallback uses is not.
        if os.path.realpath(f"/proc/self/fd/{fd}").startswith(str(tmp_path)):
            _enospc()
        return real_fsync(fd)

    monkeypatch.setattr(files.os, "fsync", full_here)
    assert main(["random-starts", "--model", str(model), "-n", "1", "--out", str(out)]) == 2
    assert out.read_text() == OLD
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    assert not list(tmp_path.glob("rs_*.png"))  # no 0-byte pictures


def test_new_files_get_the_umask_mode(tmp_path, umask_022):
    path = write_json(tmp_path / "r.json", {})
    assert stat.S_IMODE(path.stat().st_mode) == 0o644
    os.umask(0o027)
    path = write_json(tmp_path / "s.json", {})
    assert stat.S_IMODE(path.stat().st_mode) == 0o640


def test_overwriting_a_model_keeps_it_readable(tmp_path, umask_022):
    from seds_drake.ds.seds import random_stable_seds

    model = random_stable_seds(2, 2, np.random.default_rng(0))
    path = model.save(tmp_path / "m.npz")
    assert stat.S_IMODE(path.stat().st_mode) == 0o644  # not mkstemp's 0600
    os.chmod(path, 0o644)
    model.save(path)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644


def test_a_symlinked_output_is_written_through(tmp_path):
    target = tmp_path / "real" / "r.json"
    target.parent.mkdir()
    target.write_text(OLD)
    link = tmp_path / "link.json"
    link.symlink_to(target)
    write_json(link, {"new": 1})
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert json.loads(target.read_text()) == {"new": 1}
    assert sorted(p.name for p in target.parent.iterdir()) == ["r.json"]


def test_a_dangling_symlink_creates_its_target(tmp_path):
    target = tmp_path / "r.json"
    link = tmp_path / "link.json"
    link.symlink_to(target)
    write_text(link, "x")
    assert link.is_symlink() and target.read_text() == "x"


def test_a_symlinked_model_is_written_through(tmp_path):
    from seds_drake.ds.seds import random_stable_seds

    target = tmp_path / "models" / "m.npz"
    target.parent.mkdir()
    link = tmp_path / "current.npz"
    link.symlink_to(target)
    model = random_stable_seds(2, 2, np.random.default_rng(1))
    model.save(link)
    assert link.is_symlink() and target.is_file()
    np.testing.assert_array_equal(type(model).load(target).means_, model.means_)
