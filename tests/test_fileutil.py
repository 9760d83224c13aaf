"""Atomic writes (the target appears whole or not at all, with the usual permissions) and the output check."""

import os
import stat

import pytest

from meshseq._fileutil import FORCE_HINT, atomic_dir, atomic_path, check_output
from meshseq.errors import UsageError


def test_atomic_path_renames_into_place_with_umask_permissions(tmp_path):
    target = tmp_path / "out.txt"
    with atomic_path(target) as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".txt"
        tmp.write_text("hello")
        assert not target.exists()
    assert target.read_text() == "hello"
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~mask
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_atomic_path_leaves_target_untouched_on_error(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("boom")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_atomic_dir_replaces_a_folder(tmp_path):
    target = tmp_path / "frames"
    target.mkdir()
    (target / "old.obj").write_text("x")
    with atomic_dir(target) as tmp:
        (tmp / "new.obj").write_text("y")
    assert sorted(p.name for p in target.iterdir()) == ["new.obj"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frames"]


def test_check_output_refuses_existing_and_input(tmp_path):
    p = tmp_path / "a.npz"
    p.write_bytes(b"")
    with pytest.raises(UsageError, match="--force"):
        check_output(p)
    with pytest.raises(UsageError, match="input file"):
        check_output(p, force=True, inputs=[None, tmp_path / "other", p])
    with pytest.raises(UsageError, match="input folder"):
        check_output(tmp_path, force=True, inputs=[tmp_path / "."])
    assert check_output(p, force=True) == p
    assert check_output(tmp_path / "new.npz", inputs=[p]) == tmp_path / "new.npz"


def test_check_output_hint_is_the_callers(tmp_path):
    p = tmp_path / "a.npz"
    p.write_bytes(b"")
    with pytest.raises(UsageError, match=r"^.*a\.npz: output exists \(pass overwrite=True to replace it\)$"):
        check_output(p, hint="pass overwrite=True")
    with pytest.raises(UsageError, match=r"\(use --force to replace it\)$"):
        check_output(p, hint=FORCE_HINT)


def test_transaction_commits_all_outputs_together_or_none(tmp_path):
    from meshseq._fileutil import make_dirs, remove_on_commit, transaction

    stale = tmp_path / "stale.txt"
    stale.write_text("old")
    with pytest.raises(RuntimeError):
        with transaction():
            with atomic_path(tmp_path / "new" / "a.txt") as tmp:
                tmp.write_text("a")
            make_dirs(tmp_path / "made" / "deep")
            remove_on_commit(stale)
            assert not (tmp_path / "new" / "a.txt").exists()   # staged, not yet in place
            raise RuntimeError("the second output failed")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["stale.txt"]   # no output, temporary or folder made
    with transaction():
        with atomic_path(tmp_path / "new" / "a.txt") as tmp:
            tmp.write_text("a")
        with atomic_dir(tmp_path / "frames") as tmp:
            (tmp / "f.obj").write_text("f")
        remove_on_commit(stale)
    assert (tmp_path / "new" / "a.txt").read_text() == "a" and (tmp_path / "frames" / "f.obj").exists()
    assert not stale.exists() and not any(".tmp" in p.name for p in tmp_path.rglob("*"))


def test_a_signal_inside_a_critical_section_is_raised_at_its_end():
    import signal

    from meshseq._fileutil import deferred_interrupts, install_interrupt_handlers, received_signal
    from meshseq.errors import Interrupted

    restore = install_interrupt_handlers()
    try:
        done = []
        with pytest.raises(Interrupted) as e:
            with deferred_interrupts():
                signal.raise_signal(signal.SIGTERM)
                done.append("the section finished")
        assert done and e.value.signum == signal.SIGTERM and received_signal() == signal.SIGTERM
        assert isinstance(e.value, KeyboardInterrupt)
    finally:
        restore()
