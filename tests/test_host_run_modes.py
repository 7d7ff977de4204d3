"""Run folders and their files: fixed modes whatever the umask, nothing written through a planted name.

The attack (issue 25, item 9): under umask 000 the run folder was 0777;
another account planted ``run.json.tmp`` as a symlink to a file of the
victim's, and the victim's logger overwrote that file through it; she also
swapped ``ticks.csv``. The other account is played by a forked child that
drops to uid 65534 (nobody); the tests run as root in CI.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import stat
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from legswing.host.record.recorder import Recorder
from legswing.host.run.folder import create_run_dir, write_json_atomic
from tests.conftest import become_nobody


@contextlib.contextmanager
def umask(mask: int) -> Iterator[None]:
    old = os.umask(mask)
    try:
        yield
    finally:
        os.umask(old)


def as_other_user(action: Callable[[], None]) -> bool:
    """Run ``action`` in a child as uid/gid 65534; True if it succeeded."""
    if os.geteuid() != 0:
        if os.environ.get("CI"):
            raise AssertionError("CI runs these tests as root (they need setuid)")
        pytest.skip("needs root to act as another user")
    pid = os.fork()
    if pid == 0:  # the child: never returns into pytest
        code = 1
        try:
            become_nobody()
            action()
            code = 0
        except BaseException:
            code = 1
        finally:
            os._exit(code)
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status) == 0


def mode(path: Path) -> int:
    return stat.S_IMODE(os.lstat(path).st_mode)


def test_run_folder_and_files_keep_their_modes_under_umask_000(tmp_path: Path) -> None:
    with umask(0o000):
        run = create_run_dir(tmp_path / "new" / "runs")
        rec = Recorder(run, source="test", raw_capture=True)
        rec.close("done")
    assert mode(run) == 0o755
    assert mode(tmp_path / "new") == 0o755 and mode(tmp_path / "new" / "runs") == 0o755
    for name in ("ticks.csv", "run.json", "raw.bin", "swings.csv"):
        assert mode(run / name) == 0o644, name


def test_a_planted_tmp_symlink_is_not_written_through(tmp_path: Path) -> None:
    victim = tmp_path / "victim.txt"
    victim.write_text("the victim's own\n")
    victim.chmod(0o600)
    with umask(0o000):
        run = create_run_dir(tmp_path / "runs")
        # the same account's leftover, or anything that got there: unlinked, not followed
        (run / "run.json.tmp").symlink_to(victim)
        write_json_atomic(run / "run.json", {"a": 1})
    assert victim.read_text() == "the victim's own\n"
    assert (run / "run.json").read_text().startswith("{")
    assert not (run / "run.json.tmp").exists() and not (run / "run.json.tmp").is_symlink()


@pytest.fixture
def open_dir() -> Iterator[Path]:
    """A folder others may enter, as a home folder (pytest's tmp_path is root's alone)."""
    path = Path(tempfile.mkdtemp(prefix="legswing-modes-", dir="/tmp"))
    path.chmod(0o755)
    yield path
    shutil.rmtree(path, ignore_errors=True)


def test_another_user_cannot_plant_or_swap_in_a_run_folder(open_dir: Path) -> None:
    tmp_path = open_dir
    victim = tmp_path / "victim.txt"
    victim.write_text("the victim's own\n")
    victim.chmod(0o600)
    with umask(0o000):
        run = create_run_dir(tmp_path / "runs")
        rec = Recorder(run, source="test")
    mine = run / "ticks.csv"

    def plant() -> None:
        (run / "run.json.tmp").symlink_to(victim)

    def swap() -> None:
        os.rename(mine, run / "stolen.csv")
        (run / "ticks.csv").write_text("hers\n")

    planted = as_other_user(plant)
    swapped = as_other_user(swap)
    with umask(0o000):
        rec.write_sidecar()
        rec.close("done")
    assert victim.read_text() == "the victim's own\n"
    assert not planted and not swapped
    assert mine.exists() and "hers" not in mine.read_text()


def test_the_run_file_is_not_written_through_a_symlink(tmp_path: Path) -> None:
    """--run-file PATH (the twin's): its temp file is created exclusively too."""
    victim = tmp_path / "victim.txt"
    victim.write_text("keep\n")
    target = tmp_path / "run_file.json"
    (tmp_path / "run_file.json.tmp").symlink_to(victim)
    write_json_atomic(target, {"run": "x"})
    assert victim.read_text() == "keep\n"
    assert target.read_text().startswith("{")
