"""The refusals of the node shells, in one place: a bad message, a bad parameter, an unusable configuration.

:func:`dpm_ros.nodes.lifecycle.run_node` turns ``ParameterError`` and ``NodeConfigError`` raised at
start into one ERROR line and exit status 2; ``CommandError`` is a refused message (logged, dropped).
"""

from __future__ import annotations


class CommandError(ValueError):
    """A command message that violates the contract (missing joint, NaN, out of range)."""


class ParameterError(ValueError):
    """A parameter value (or combination) the node refuses; the message is the reason."""


class NodeConfigError(ValueError):
    """A node cannot start with its configuration (unknown track, unreadable file...)."""
