"""What a source of candidates returns: its candidates and what it found."""
from __future__ import annotations

from dataclasses import dataclass, field

from ..effects import Candidate


@dataclass
class Proposal:
    source: str
    candidates: list[Candidate] = field(default_factory=list)
    report: dict = field(default_factory=dict)       # JSON-ready: what the source found
    notes: list[str] = field(default_factory=list)   # one line each, for the text report
