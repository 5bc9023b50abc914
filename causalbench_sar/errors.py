"""The one exception type for bad input: the CLI prints its message as one line and exits 2."""


class InputError(ValueError):
    """Bad input from a user: a file, field, flag or parameter that is not what was expected.

    The message names the culprit and what was expected, in one line.
    """
