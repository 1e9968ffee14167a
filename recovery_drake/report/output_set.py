"""A run's output folder replaced as one unit, by one run at a time.

The files of a run (or of an analysis) are written into a new hidden folder
beside the output folder and, once all are complete, swapped in for it with a
single ``renameat2(RENAME_EXCHANGE)`` (Linux; a pair of renames where the file
system does not support it).  So a reader sees the old set or the new one,
never a mix, whatever fails or kills the writer part-way: a full disk, an
unwritable file, SIGKILL.  What a killed writer leaves (its hidden staging or
the swapped-out old folder) is removed by the next run into that folder.

``output_lock`` holds an exclusive ``flock`` on a hidden lock file beside the
folder for the whole command, so a second run into the same folder is refused
at once instead of silently replacing the first one's results.  The kernel
releases the lock when a process dies, so no stale lock survives a kill.
"""

import contextlib
import ctypes
import errno
import fcntl
import glob
import os
import re
import shutil
import stat
import tempfile
from pathlib import Path

_AT_FDCWD = -100
_RENAME_EXCHANGE = 2


class OutputError(RuntimeError):
    """The output folder or file cannot be written."""


def _hidden(output_dir: Path, kind: str) -> str:
    return f".{output_dir.name}.{kind}"


def resolve_output_folder(output_dir) -> Path:
    """The absolute folder a set is swapped into: a symbolic link to a folder is
    followed (the results go into its target, and the link stays); a dangling
    one is refused.

    Raises:
        OutputError: a dangling symbolic link.
    """
    output_dir = Path(output_dir).absolute()
    if output_dir.is_symlink():
        if not output_dir.exists():
            raise OutputError(
                f"{output_dir}: is a symbolic link to {os.readlink(output_dir)}, which does "
                "not exist"
            )
        output_dir = output_dir.resolve()
    return output_dir


def _remove(path: Path) -> None:
    """Removes a folder tree, or a file or symbolic link, ignoring errors."""
    if path.is_symlink() or not path.is_dir():
        with contextlib.suppress(OSError):
            path.unlink()
    else:
        with contextlib.suppress(OSError):  # a read-only old folder (mode 555)
            path.chmod(0o700)
        shutil.rmtree(path, ignore_errors=True)


# replaced_whole's temporary of a file NAME: ".NAME.<pid>.tmp".
_REPLACED_TEMPORARY = re.compile(r"\.(.+)\.\d+\.tmp")


@contextlib.contextmanager
def replaced_whole(path: Path):
    """Yields a hidden temporary path beside ``path`` to write one file into;
    when the block ends it is flushed to disk and renamed onto ``path``, so a
    reader sees the old file or the new one, never a part.  On any error the
    temporary is removed and the error passes on (OSError for a full disk)."""
    path = Path(path)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        yield temporary
        with open(temporary, "rb") as file:
            os.fsync(file.fileno())
        os.replace(temporary, path)
        folder = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(folder)  # the rename itself, on disk
        finally:
            os.close(folder)
    except BaseException:
        with contextlib.suppress(OSError):
            temporary.unlink()
        raise


@contextlib.contextmanager
def output_lock(output_dir):
    """Holds the output folder for this process; a second holder is refused.

    Raises:
        OutputError: another process holds it, or the lock cannot be made.
    """
    output_dir = resolve_output_folder(output_dir)
    try:
        output_dir.parent.mkdir(parents=True, exist_ok=True)
        handle = open(output_dir.parent / _hidden(output_dir, "lock"), "a")  # noqa: SIM115
    except OSError as error:
        raise OutputError(f"{output_dir}: cannot write the results: {error.strerror}") from None
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise OutputError(
                f"{output_dir}: another run is writing into this folder; wait for it or "
                "choose another --output"
            ) from None
        yield output_dir
    finally:
        handle.close()  # releases the lock


def _exchange(a: Path, b: Path) -> bool:
    """Swaps two paths atomically (renameat2); False where that is unsupported."""
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except AttributeError:
        return False
    result = renameat2(
        _AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), ctypes.c_uint(_RENAME_EXCHANGE)
    )
    if result == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP):
        return False
    raise OSError(code, os.strerror(code), str(b))


def leftover_pattern(output_dir: Path) -> re.Pattern:
    """The names of what a killed writer of ``output_dir`` leaves beside it: its
    hidden stagings (mkdtemp's 8 random characters, and ".old" for a
    swapped-out set).  The name is escaped, so that "o*" or a folder named
    "x.staging-foo" (whose lock is ".x.staging-foo.lock") match nothing else."""
    prefix = _hidden(Path(output_dir), "staging-")
    return re.compile(re.escape(prefix) + r"[a-z0-9_]{8}(\.old)?")


def remove_leftovers(output_dir: Path) -> None:
    """Removes what killed writers left beside the folder (hold output_lock first)."""
    own = leftover_pattern(output_dir)
    for path in output_dir.parent.glob(glob.escape(_hidden(output_dir, "staging-")) + "*"):
        if own.fullmatch(path.name):
            _remove(path)


def check_only_outputs(output_dir: Path, names, patterns=()) -> None:
    """Refuses a path that is not a folder, or a folder holding files that are
    not part of an output set (swapping the folder would drop them, so they are
    named instead).

    Args:
        output_dir: the folder.
        names: the file names a set may hold.
        patterns: glob patterns of other names a set may hold (an older run's
            animation page, ``*.html``), which the new set replaces.

    Raises:
        OutputError: naming the first few foreign entries.
    """
    if output_dir.exists() and not output_dir.is_dir():
        raise OutputError(f"{output_dir}: cannot write the results: it is not a folder")
    if not output_dir.is_dir():
        return
    allowed = set(names)

    def ours(name):
        # A set's file, or what a killed replaced_whole left of one.
        leftover = _REPLACED_TEMPORARY.fullmatch(name)
        name = leftover.group(1) if leftover else name
        return name in allowed or any(Path(name).match(pattern) for pattern in patterns)

    foreign = sorted(p.name for p in output_dir.iterdir() if not ours(p.name))
    if foreign:
        shown = ", ".join(foreign[:3]) + (", ..." if len(foreign) > 3 else "")
        raise OutputError(
            f"{output_dir}: holds files that are not this command's results ({shown}); "
            "they would be replaced: choose another --output"
        )


@contextlib.contextmanager
def output_set(output_dir, names, patterns=()):
    """Yields a staging folder; on success it becomes ``output_dir`` in one step.

    Args:
        output_dir: the folder (created if missing).
        names: every file name an output set may hold; a folder holding other
            files is refused (check_only_outputs) before anything is written.
        patterns: glob patterns of other names an older set may hold.

    Raises:
        OutputError: one line naming the folder and the reason (a full disk,
            an unwritable folder, foreign files); ``output_dir`` is as it was.
    """
    output_dir = resolve_output_folder(output_dir)
    check_only_outputs(output_dir, names, patterns)
    remove_leftovers(output_dir)
    try:
        output_dir.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(
            tempfile.mkdtemp(prefix=_hidden(output_dir, "staging-"), dir=output_dir.parent)
        )
    except OSError as error:
        raise OutputError(f"{output_dir}: cannot write the results: {error.strerror}") from None
    try:
        try:
            yield staging
        except OSError as error:
            where = f" {Path(error.filename).name}" if error.filename else ""
            raise OutputError(
                f"{output_dir}: cannot write{where}: {error.strerror or error}; "
                "the folder is as it was"
            ) from None
        # mkdtemp makes it 0700: the new folder gets the old one's permissions.
        mode = stat.S_IMODE(output_dir.stat().st_mode) if output_dir.is_dir() else 0o755
        staging.chmod(mode)
        try:
            if output_dir.exists():
                if not _exchange(staging, output_dir):
                    old = staging.with_name(staging.name + ".old")
                    os.rename(output_dir, old)
                    os.rename(staging, output_dir)
                    staging = old
            else:
                os.rename(staging, output_dir)
        except OSError as error:
            raise OutputError(
                f"{output_dir}: cannot put the results in place: {error.strerror}"
            ) from None
    finally:
        _remove(staging)
