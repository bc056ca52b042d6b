"""Errors that the CLI turns into one clear line and exit code 2."""


class AhcError(Exception):
    """A user-facing error: bad input, not a bug. Its message is one line."""


class ConfigError(AhcError):
    """A config that cannot be composed or holds an out-of-range value."""


class RunDirError(AhcError):
    """A run folder that is missing, partial or corrupt."""


class WriteError(RunDirError):
    """A file of a run that could not be written (a full disk, a folder made read-only, a quota);
    what was there before stays whole."""


def brief(exc: BaseException) -> str:
    """``Type: first line of the message``, for quoting a library's error inside ours.

    The first non-empty line whole (what follows it is a traceback or a hint that spans lines):
    a message cut to a width loses its end mid-word.
    """
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    return f"{type(exc).__name__}: {lines[0]}" if lines else type(exc).__name__


def os_error(exc: OSError) -> str:
    """An OSError as one line: what the OS said, and about which file."""
    what = exc.strerror or brief(exc)
    names = [str(n) for n in (exc.filename, exc.filename2) if n is not None]
    return f"{' -> '.join(names)}: {what}" if names else what
