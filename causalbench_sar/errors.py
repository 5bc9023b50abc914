"""The one exception type for bad input: the CLI prints its message as one line and exits 2.

Any other exception reaching the CLI's boundary (``cli.main``) is a bug: one line that says so,
exit 1; ``causalbench --debug ...`` prints its traceback.
"""


class InputError(ValueError):
    """Bad input from a user: a file, field, flag or parameter that is not what was expected.

    The message names the culprit and what was expected, in one line.
    """
