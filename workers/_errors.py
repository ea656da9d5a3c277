"""The one exception type for bad user input, shared by every layer."""

__all__ = ["InputError"]


class InputError(ValueError):
    """Bad user input: a parameter, setting, spec field or path.

    The message is one line that names the offending field, shows the value with ``!r``,
    states the rule and suggests the fix. The CLI prints it and exits with status 2.
    """
