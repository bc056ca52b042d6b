"""Errors that the CLI turns into one clear line and exit code 2."""


class AhcError(Exception):
    """A user-facing error: bad input, not a bug. Its message is one line."""


class ConfigError(AhcError):
    """A config that cannot be composed or holds an out-of-range value."""


class RunDirError(AhcError):
    """A run folder that is missing, partial or corrupt."""
