"""The one exception type of the bag package: every problem with a bag, as a one-line message."""

from __future__ import annotations


class BagError(ValueError):
    """A bag that cannot be read or written: wrong path, bad metadata, damaged MCAP, unknown type.

    The message is one line and says what to do where there is something to do (for example
    ``run `dpm-ros bag repair DIR```).
    """
