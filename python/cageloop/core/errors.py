"""Errors that cageloop reports to its user, and the checks its options share."""

import math

import numpy as np


class CageloopInputError(ValueError):
    """Bad user input: an unreadable or invalid file, object or option.

    The message is a single line that starts in lower case and says what is
    wrong and with what, e.g. ``cannot read 'foo.obj': no such file``. The
    command line prints it as ``cageloop: error: <message>`` and exits with
    status 2, without a traceback.

    Any line breaks or runs of whitespace in ``message`` (for example from a
    wrapped third-party exception) are collapsed into single spaces, so the
    one-line contract holds whatever the caller passes.
    """

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))


def is_finite_number(value) -> bool:
    """Whether `value` is a real, finite number (an int, float or numpy
    scalar; not a bool, str or None): what every numeric option is checked
    for before its range."""
    return (not isinstance(value, bool) and isinstance(value, (int, float, np.floating, np.integer))
            and math.isfinite(value))


def is_whole_number(value, low: int, high: int) -> bool:
    """Whether `value` is an int or numpy integer (not a bool) from `low`
    to `high`: what every count, seed and size in cells is checked for."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool) and low <= value <= high


#: The largest seed any stage takes (numpy's generators take 64-bit seeds).
MAX_SEED = 2**63 - 1


def check_seed(seed) -> None:
    """Raise CageloopInputError unless `seed` is a whole number from 0 to
    :data:`MAX_SEED`."""
    if not is_whole_number(seed, 0, MAX_SEED):
        raise CageloopInputError(f"seed must be a whole number from 0 to {MAX_SEED}, got {seed!r}")
