"""A unit's sessions by name: `BAG` (the unit is named by its bag) or `NAME=BAG[,BAG...]`."""
from __future__ import annotations

from pathlib import Path

from ..errors import UserError


def parse_units(specs, option: str) -> dict[str, tuple[str, ...]]:
    """{unit name: its bags} from the command-line form; every bag must exist and appear once."""
    units: dict[str, tuple[str, ...]] = {}
    seen: set[str] = set()
    for spec in specs:
        name, sep, rest = str(spec).partition("=")
        bags = tuple(b for b in rest.split(",") if b) if sep else (str(spec),)
        if not sep:
            name = Path(str(spec).rstrip("/")).name
        if not name or not bags:
            raise UserError(f"{option} {spec}: write BAG or NAME=BAG[,BAG...]")
        if name in units:
            raise UserError(f"{option} {spec}: unit {name} given twice")
        for bag in bags:
            key = str(Path(bag).resolve())
            if not Path(bag).exists():
                raise UserError(f"{option} {spec}: {bag}: no such bag")
            if key in seen:
                raise UserError(f"{option} {spec}: {bag} given twice")
            seen.add(key)
        units[name] = bags
    return units


def all_bags(units: dict[str, tuple[str, ...]]) -> list[str]:
    return [b for bags in units.values() for b in bags]
