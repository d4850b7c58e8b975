"""Output that survives a second process and a signal: one writer per output folder, files
published at once, and the stop signals of the command line.

* :func:`exclusive` holds an advisory lock (``filelock``) on a hidden file beside the
  output folder (``.NAME.cosim-lock``, holding the owner's pid) for as long as a command
  writes there; a second ``cosim`` on the same folder is refused at once
  (:class:`OutputError`, naming the folder and the other process).
* :func:`check_run_folder`, :func:`staging_folder` and :func:`publish`: ``cosim run``
  writes into a temporary folder beside ``--out`` and renames it into place when its files
  are written; a folder that holds a finished run is replaced as a whole, a folder that
  holds anything else is refused.
* :func:`install_stop_handlers`: SIGINT, SIGTERM and SIGHUP stop a command alike. The
  first raises KeyboardInterrupt (the partial result is written, marked interrupted);
  later ones, and any that arrive inside :func:`protected` (while files are written),
  are only recorded, so that shutdown always finishes writing what is done.
  :func:`stop_status` is the exit status of the first: 128 + its number (130, 143, 129).
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import re
import shutil
import signal
import sys
import tempfile
import threading
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from types import FrameType

LOCK_SUFFIX = ".cosim-lock"
RUN_FILES = frozenset({"result.csv", "run.json", "attitude.png", "path.png", "position.png"})
"""The files a finished ``cosim run`` folder holds (run.json always)."""
STAGING_PREFIX = ".tmp-"
STOP_SIGNALS = tuple(s for s in (getattr(signal, n, None) for n in ("SIGINT", "SIGTERM",
                                                                     "SIGHUP")) if s is not None)


class OutputError(Exception):
    """An output folder that cannot be written now (busy, foreign content): one line."""


# --------------------------------------------------------------------------- the lock


def lock_path(out: Path) -> Path:
    """The lock file of the output folder ``out``: ``.NAME.cosim-lock`` beside it (a hash of
    the name when that would be longer than the file system allows)."""
    full = Path(os.path.abspath(out))
    name = full.name or "root"
    lock = f".{name}{LOCK_SUFFIX}"
    if len(os.fsencode(lock)) > 255:
        lock = f".{hashlib.sha256(os.fsencode(name)).hexdigest()[:32]}{LOCK_SUFFIX}"
    return full.parent / lock


def _owner(path: Path) -> str:
    try:
        text = path.read_text(errors="replace").strip()
    except OSError:
        text = ""
    return f"pid {text}" if text.isdigit() else "pid unknown"


@contextlib.contextmanager
def exclusive(out: Path, option: str = "--out", *, inside: bool = False) -> Iterator[None]:
    """Hold the lock of ``out`` (its parent must exist) while the block runs; raise
    :class:`OutputError` at once when another process holds it.

    ``inside``: when the lock cannot be made beside ``out`` (a parent that cannot be
    written), take ``out/.cosim-lock`` instead (for a folder that is never replaced whole).
    """
    from filelock import FileLock, Timeout

    path = lock_path(out)
    if inside and not os.access(path.parent, os.W_OK) and Path(out).is_dir():
        path = Path(out) / LOCK_SUFFIX
    lock = FileLock(str(path), timeout=0, thread_local=False)
    try:
        lock.acquire()
    except Timeout:
        raise OutputError(f"{option} {out}: another cosim process ({_owner(path)}) is writing "
                          "there; wait for it to end or choose another folder") from None
    except OSError as exc:
        raise OutputError(f"{option} {out}: cannot lock {path.name} beside it: "
                          f"{exc.strerror or exc}") from None
    try:
        with contextlib.suppress(OSError):
            path.write_text(f"{os.getpid()}\n")
        yield
    finally:
        with contextlib.suppress(OSError):
            path.write_text("")
        lock.release()


# --------------------------------------------------------------------------- cosim run's folder


def is_run_folder(folder: Path) -> bool:
    """True when ``folder`` holds a ``cosim run`` or ``cosim fly`` result and nothing else
    (run.json of format cosim-run/1 or cosim-flight/1, plus result.csv and the figures if
    written)."""
    try:
        names = {p.name for p in folder.iterdir()}
        if "run.json" not in names or not names <= RUN_FILES:
            return False
        doc = json.loads((folder / "run.json").read_text())
    except (OSError, ValueError):
        return False
    return isinstance(doc, dict) and doc.get("format") in ("cosim-run/1", "cosim-flight/1")


def check_run_folder(out: Path, option: str = "--out") -> None:
    """Refuse ``out`` unless it is missing, empty or a finished run (replaced as a whole)."""
    try:
        entries = sorted(p.name for p in out.iterdir())
    except FileNotFoundError:
        return
    except OSError as exc:
        raise OutputError(f"{option} {out}: cannot read it: {exc.strerror or exc}") from None
    if not entries or is_run_folder(out):
        return
    foreign = [n for n in entries if n not in RUN_FILES] or entries
    shown = ", ".join(repr(n) for n in foreign[:3]) + (", ..." if len(foreign) > 3 else "")
    raise OutputError(f"{option} {out}: holds {shown}, which is not a cosim run result; "
                      "choose an empty or new folder (a finished run there is replaced)")


def _staging_pattern(out: Path) -> re.Pattern[str]:
    return re.compile(re.escape(f"{STAGING_PREFIX}{_stem(out)}-") + r"[a-z0-9_]{8}$")


def _stem(out: Path) -> str:
    return (Path(os.path.abspath(out)).name or "root")[:60]


def staging_folder(out: Path) -> Path:
    """A new temporary folder beside ``out`` (call with its lock held): the run writes there.
    Left-over staging folders of ``out`` from a killed process are removed first."""
    parent = Path(os.path.abspath(out)).parent
    pattern = _staging_pattern(out)
    with contextlib.suppress(OSError):
        for p in parent.iterdir():
            if pattern.match(p.name) and p.is_dir() and not p.is_symlink():
                shutil.rmtree(p, ignore_errors=True)
    tmp = Path(tempfile.mkdtemp(prefix=f"{STAGING_PREFIX}{_stem(out)}-", dir=parent))
    mask = os.umask(0o022)
    os.umask(mask)
    os.chmod(tmp, 0o777 & ~mask)  # as a folder made with mkdir (mkdtemp's is private)
    return tmp


def swap_in(new: Path, final: Path, aside: Path | None) -> None:
    """Put folder ``new`` at ``final``: a folder there is first moved to ``aside`` (None:
    there is none to keep), put back if the move of ``new`` fails, and deleted only
    once ``new`` is in place, so a finished result is never without a copy on disk."""
    if aside is not None:
        os.rename(final, aside)
    try:
        os.rename(new, final)
    except OSError:
        if aside is not None:
            os.rename(aside, final)
        raise
    if aside is not None:
        shutil.rmtree(aside, ignore_errors=True)


def publish(tmp: Path, out: Path, option: str = "--out") -> None:
    """Move the written folder ``tmp`` to ``out`` at once (signals held off meanwhile).

    An empty or missing ``out`` is replaced by the rename; a finished run is first moved
    aside and deleted after. Anything else is refused (:class:`OutputError`), ``tmp`` kept.
    """
    with protected():
        check_run_folder(out, option)
        aside = None
        if out.exists() and any(out.iterdir()):
            aside = out.parent / f"{STAGING_PREFIX}{_stem(out)}-old-{uuid.uuid4().hex[:8]}"
        swap_in(tmp, out, aside)


def discard(tmp: Path) -> None:
    """Remove a staging folder that is not published."""
    shutil.rmtree(tmp, ignore_errors=True)


def name_too_long(path: Path) -> str | None:
    """The first component of ``path`` longer than the file system allows, or None."""
    for part in Path(path).parts:
        try:
            if len(os.fsencode(part)) > 255:
                return part
        except UnicodeError:
            return part
    return None


def os_reason(exc: OSError) -> str:
    """A one-line reason for ``exc`` (``File name too long``)."""
    if exc.errno == errno.ENAMETOOLONG:
        return "a file name in the path is longer than the file system allows"
    return exc.strerror or type(exc).__name__


# --------------------------------------------------------------------------- stop signals

_received: list[int] = []
_protected_depth = 0
_said = False


def _say_once(signum: int) -> None:
    global _said
    if not _said:
        _said = True
        with contextlib.suppress(Exception):
            print(f"cosim: {signal.Signals(signum).name} received while stopping; finishing "
                  "the files of what is done", file=sys.stderr, flush=True)


def _on_stop_signal(signum: int, frame: FrameType | None) -> None:
    """The handler of SIGINT, SIGTERM and SIGHUP (see the module docstring)."""
    first = not _received
    _received.append(signum)
    if first and _protected_depth == 0:
        raise KeyboardInterrupt
    _say_once(signum)


_on_stop_signal.cosim_stop = True  # type: ignore[attr-defined]
"""Marks the handler for the master, which chains its own Ctrl-C note in front of it."""


def install_stop_handlers() -> Callable[[], None]:
    """Install the stop handlers (main thread only); returns the function that restores the
    previous handlers and forgets the signals received."""
    if (threading.current_thread() is not threading.main_thread()
            or any(signal.getsignal(s) is _on_stop_signal for s in STOP_SIGNALS)):  # already
        return lambda: None
    old = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    _received.clear()
    for s in STOP_SIGNALS:
        if old[s] is not signal.SIG_IGN:  # an ignored signal stays ignored (nohup, a `&` job)
            signal.signal(s, _on_stop_signal)

    def restore() -> None:
        global _said
        for s, h in old.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
        _received.clear()
        _said = False

    return restore


def stop_signal() -> int | None:
    """The first stop signal received since :func:`install_stop_handlers`, or None."""
    return _received[0] if _received else None


def stop_status(default: int = 130) -> int:
    """128 + the first stop signal's number (130 SIGINT, 143 SIGTERM, 129 SIGHUP), or
    ``default`` when none was received (a KeyboardInterrupt raised otherwise)."""
    sig = stop_signal()
    return default if sig is None else 128 + int(sig)


def stop_name() -> str:
    """``SIGTERM`` (the first stop signal), or ``KeyboardInterrupt``."""
    sig = stop_signal()
    return "KeyboardInterrupt" if sig is None else signal.Signals(sig).name


@contextlib.contextmanager
def protected() -> Iterator[None]:
    """Hold stop signals off while the block writes files: they are recorded (see
    :func:`stop_signal`) and never raise inside it."""
    global _protected_depth
    _protected_depth += 1
    try:
        yield
    finally:
        _protected_depth -= 1
