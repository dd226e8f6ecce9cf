"""Errors of the vehicle simulator core."""


class VehicleError(Exception):
    """Base class of vehicle simulator errors."""


class VehicleConfigError(VehicleError, ValueError):
    """A vehicle configuration file is unreadable or holds an invalid value."""
