"""Helpers for tests that drive a real ``hybrid`` process."""


def wait_for(stream, needle: str) -> str:
    """Read stderr lines until one holds ``needle`` (the marker; no fixed sleeps); returns the
    lines read."""
    seen = []
    for line in stream:
        seen.append(line)
        if needle in line:
            return "".join(seen)
    raise AssertionError(f"{needle!r} never came; stderr: {''.join(seen)}")
