"""The one exception type of the track package, so callers can catch bad track files cleanly."""

from __future__ import annotations


class TrackError(ValueError):
    """Invalid track file, unknown track name or invalid friction override (one-line message)."""
