"""One clear line for faults of the machine rather than of sgbench: a full disk, a folder it
may not write, a file where a folder should be, a database that is not one.

:func:`environment_error_message` turns such an exception into what happened, where, and
what to do; the command line prints it and exits with code 2 instead of a traceback. What
was committed before (records are committed one by one) stays, so the advice is always to
fix the cause and rerun the same command.
"""

from __future__ import annotations

import errno
import sqlite3

_FULL = (errno.ENOSPC, getattr(errno, "EDQUOT", errno.ENOSPC), errno.EFBIG)
_DENIED = (errno.EACCES, errno.EPERM, errno.EROFS)
_SHAPE = (errno.ENOTDIR, errno.EISDIR, errno.EEXIST)
RERUN = "the records committed so far are kept, and it resumes from them"


def disk_full_message(where: str | None) -> str:
    place = f" writing {where}" if where else ""
    return f"no space left on the device{place}: free some space and rerun the same command ({RERUN})"


def environment_error_message(exc: BaseException) -> str | None:
    """The one-line message for an environment fault, or None if ``exc`` is not one."""
    if isinstance(exc, OSError):
        where = exc.filename if exc.filename is not None else None
        if exc.filename2 is not None:
            where = f"{where} -> {exc.filename2}"
        what = exc.strerror or str(exc)
        if exc.errno in _FULL:
            return disk_full_message(where)
        if exc.errno in _DENIED:
            return (f"{where}: {what} (read-only or no permission): choose a folder you can write to"
                    if where else f"{what}: choose a folder you can write to")
        if exc.errno in _SHAPE:
            return f"{where}: {what}: a file stands where a folder should be (or the reverse); give another path"
        return f"{where}: {what}" if where else f"{type(exc).__name__}: {what}"
    if isinstance(exc, (sqlite3.ProgrammingError, sqlite3.InterfaceError, sqlite3.IntegrityError)):
        return None  # sgbench's own mistake, not the machine's: its traceback is the report
    if isinstance(exc, sqlite3.Error):
        code = getattr(exc, "sqlite_errorcode", None)
        if code == sqlite3.SQLITE_FULL or "disk is full" in str(exc):
            return disk_full_message("a record database")
        if code == getattr(sqlite3, "SQLITE_READONLY", 8) or "readonly database" in str(exc):
            return f"a record database is read-only ({exc}): choose a folder you can write to"
        return (f"a record database cannot be used ({type(exc).__name__}: {exc}): move it away or use another "
                f"--out folder")
    if isinstance(exc, RuntimeError):  # torch.save reports a failed write as a RuntimeError
        text = str(exc)
        if "No space left on device" in text:
            return disk_full_message(None)
        if "file write failed" in text or "PytorchStreamWriter failed" in text:
            first = text.strip().splitlines()[0][:200]
            return (f"a checkpoint could not be written ({first}): is the disk full or the folder read-only? "
                    f"Free some space or choose another --out, and rerun the same command (training resumes "
                    f"from its last checkpoint)")
    return None
