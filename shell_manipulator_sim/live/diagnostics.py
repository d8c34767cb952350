"""The text and stamps of the nodes' state topics (DiagnosticArray status and statistics)."""
from __future__ import annotations

from typing import Any


def status_value(value: Any) -> str:
    """A diagnostic KeyValue's text: floats round-trip (repr), NaN as nan, booleans as YAML does, None empty."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if value != value else repr(value)
    if value is None:
        return ""
    return str(value)


class StampSequence:
    """Header stamps of a state topic that is published on change (status, statistics): never repeated nor
    going back; a change at an unchanged time is stamped 1 ns after the previous message."""

    def __init__(self) -> None:
        self.last_ns = -1

    def next(self, stamp_ns: int) -> int:
        if self.last_ns >= 0 and stamp_ns <= self.last_ns:
            stamp_ns = self.last_ns + 1
        self.last_ns = stamp_ns
        return stamp_ns

    def reset(self) -> None:
        self.last_ns = -1
