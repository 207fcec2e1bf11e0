"""Outputs never destroy: an output directory keeps what the user had in it; a regular file given
as an output directory is refused; every file is written whole; errors name the user's path."""

import json
import os

import numpy as np
import pytest

from ssstack.app.cli import main
from ssstack.model.errors import SsstackError
from ssstack.io.atomic import (OutputError, atomic_write, check_directory, ensure_directory, save_figure,
                              save_npz, write_text)


def _user_files(d):
    """A user's directory with a file and a subdirectory ssstack must not touch."""
    d.mkdir(parents=True, exist_ok=True)
    (d / "notes.txt").write_text("mine\n")
    (d / "sub").mkdir()
    (d / "sub" / "data.csv").write_text("1,2\n")
    return {"notes.txt": "mine\n", "sub/data.csv": "1,2\n"}


def _assert_kept(d, files):
    for name, text in files.items():
        assert (d / name).read_text() == text


def _no_temporaries(d):
    assert not [p for p in d.rglob(".*") if ".tmp" in p.name]


def test_modes_animate_keeps_the_users_files(tmp_path, capsys):
    out = tmp_path / "anim"
    kept = _user_files(out)
    assert main(["modes", "single-stage-viton", "--animate", "1", "--out", str(out)]) == 0
    _assert_kept(out, kept)
    assert (out / "mode-01.gif").read_bytes()[:3] == b"GIF"
    assert (out / "mode-01.png").read_bytes()[:4] == b"\x89PNG"
    _no_temporaries(out)


def test_diagnose_keeps_the_users_files(tmp_path, capsys):
    out = tmp_path / "diag"
    kept = _user_files(out)
    assert main(["diagnose", "single-stage-viton", "single-stage-viton-damping", "--out", str(out),
                 "--max-findings", "1"]) == 0
    _assert_kept(out, kept)
    assert json.loads((out / "diagnosis.json").read_text())["extended_stack"].endswith("-extended.toml")
    assert list(out.glob("compare-*.png"))
    _no_temporaries(out)


def test_report_keeps_the_users_files_and_rewrites_its_own(tmp_path, capsys):
    out = tmp_path / "rep"
    kept = _user_files(out)
    (out / "index.html").write_text("old page")          # a file of the name ssstack writes: replaced
    assert main(["report", "single-stage-viton", "--out", str(out)]) == 0
    _assert_kept(out, kept)
    assert "single-stage-viton" in (out / "index.html").read_text()
    _no_temporaries(out)


@pytest.mark.parametrize("argv", [
    ["modes", "single-stage-viton", "--animate", "1", "--out"],
    ["diagnose", "single-stage-viton", "single-stage-viton-damping", "--out"],
    ["report", "single-stage-viton", "--out"],
    ["control", "active-platform", "--out"],          # refused before the (slow) design
])
def test_a_regular_file_as_out_is_refused_in_one_line(tmp_path, capsys, argv):
    f = tmp_path / "plain.txt"
    f.write_text("keep me")
    assert main(argv + [str(f)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("ssstack: error: ")
    assert str(f) in err and "not a directory" in err
    assert f.read_text() == "keep me"


def test_a_parent_of_the_working_directory_as_out_deletes_nothing(tmp_path, capsys, monkeypatch):
    top = tmp_path / "top"
    kept = _user_files(top)
    cwd = top / "work"
    cwd.mkdir()
    (cwd / "here.txt").write_text("here")
    monkeypatch.chdir(cwd)
    assert main(["modes", "single-stage-viton", "--animate", "1", "--out", ".."]) == 0
    _assert_kept(top, kept)
    assert (cwd / "here.txt").read_text() == "here" and os.getcwd() == str(cwd)
    assert (top / "mode-01.gif").exists()


def test_write_design_keeps_the_users_files(tmp_path):
    from types import SimpleNamespace

    from reduction.descriptor import DescriptorSystem
    from ssstack.control.design import write_design

    sys_ = DescriptorSystem(np.eye(1), -np.eye(1), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1)),
                            ["x"], ["u"], ["y"])
    res = SimpleNamespace(controller=sys_, closed_loop=sys_, to_json=lambda: {"gamma": 0.5})
    out = tmp_path / "ctl"
    kept = _user_files(out)
    write_design(res, out)
    _assert_kept(out, kept)
    assert json.loads((out / "design.json").read_text()) == {"gamma": 0.5}
    back = DescriptorSystem.from_npz(out / "controller.npz")
    np.testing.assert_array_equal(back.A, sys_.A)
    with pytest.raises(OutputError, match="plain"):
        (tmp_path / "plain").write_text("x")
        write_design(res, tmp_path / "plain")
    assert (tmp_path / "plain").read_text() == "x"


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    p = tmp_path / "a.txt"
    p.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_write(p) as fh:
            fh.write("new, half")
            raise RuntimeError("interrupted")
    assert p.read_text() == "old"
    assert [q.name for q in tmp_path.iterdir()] == ["a.txt"]


def test_write_errors_name_the_users_path_not_the_temporary(tmp_path):
    d = tmp_path / "ro"
    d.mkdir()
    os.chmod(d, 0o500)
    try:
        if os.access(d, os.W_OK):          # running as root: permissions do not bind
            pytest.skip("directory permissions are not enforced for this user")
        with pytest.raises(OutputError) as exc:
            write_text(d / "x.json", "{}")
        assert str(d / "x.json") in str(exc.value) and ".tmp" not in str(exc.value)
    finally:
        os.chmod(d, 0o700)


def test_a_directory_as_an_output_file_is_refused(tmp_path, capsys):
    d = tmp_path / "isdir.csv"
    d.mkdir()
    (d / "inner").write_text("x")
    assert main(["frf", "single-stage-viton", "--n", "3", "--out", str(d)]) == 2
    err = capsys.readouterr().err
    assert str(d) in err and "is a directory" in err and err.count("\n") == 1
    assert (d / "inner").read_text() == "x"


def test_a_file_in_the_path_of_an_output_is_an_error_naming_it(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(OutputError, match="is not a directory"):
        check_directory(f / "sub")
    with pytest.raises(OutputError, match="is not a directory"):
        write_text(f / "out.json", "{}")
    assert f.read_text() == "x"
    assert isinstance(OutputError("x"), SsstackError)


def test_outputs_get_ordinary_permissions_and_figures_are_whole(tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    umask = os.umask(0o022)
    try:
        fig = plt.figure()
        p = save_figure(fig, ensure_directory(tmp_path / "new" / "deep") / "f.png")
        plt.close(fig)
    finally:
        os.umask(umask)
    assert p.read_bytes()[:4] == b"\x89PNG"
    assert p.stat().st_mode & 0o777 == 0o644


def test_save_npz_round_trips(tmp_path):
    from reduction.descriptor import DescriptorSystem
    sys_ = DescriptorSystem(np.eye(2), -np.eye(2), np.ones((2, 1)), np.ones((1, 2)), np.zeros((1, 1)))
    p = save_npz(sys_, tmp_path / "s.npz")
    np.testing.assert_array_equal(DescriptorSystem.from_npz(p).B, sys_.B)


def test_a_failing_rename_is_reported_on_the_users_path(tmp_path, monkeypatch):
    import errno

    import ssstack.io.atomic as io_utils

    def fail(src, dst):
        raise OSError(errno.ENOSPC, "No space left on device", src)

    monkeypatch.setattr(io_utils.os, "replace", fail)
    with pytest.raises(OutputError) as exc:
        write_text(tmp_path / "r.json", "{}")
    assert str(exc.value) == f"{tmp_path / 'r.json'}: cannot write: No space left on device"
    assert list(tmp_path.iterdir()) == []
