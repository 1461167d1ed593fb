"""Helpers for tests that drive a real ``hybrid`` process."""
import subprocess
import sys
from pathlib import Path

#: the child that signals itself at a chosen simulated time (its docstring says how)
SIGNAL_CHILD = Path(__file__).resolve().with_name("signal_child.py")


def wait_for(stream, needle: str) -> str:
    """Read stderr lines until one holds ``needle`` (the marker; no fixed sleeps); returns the
    lines read."""
    seen = []
    for line in stream:
        seen.append(line)
        if needle in line:
            return "".join(seen)
    raise AssertionError(f"{needle!r} never came; stderr: {''.join(seen)}")


def signalled(signals: str, at: float, *args, **kw) -> subprocess.Popen:
    """``hybrid *args`` in a real process that raises ``signals`` (e.g. "SIGINT",
    "SIGINT,SIGINT", "SIGKILL") in itself once its run has simulated ``at`` seconds (for
    SIGKILL: and written its first periodic checkpoint); stderr piped as text, stdout
    dropped unless ``stdout`` says otherwise."""
    kw.setdefault("stdout", subprocess.DEVNULL)
    return subprocess.Popen([sys.executable, str(SIGNAL_CHILD), signals, str(at), *map(str, args)],
                            stderr=subprocess.PIPE, text=True, **kw)
