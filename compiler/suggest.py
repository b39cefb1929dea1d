""""Did you mean ...?": the closest known name to a misspelt one."""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = ["UNIT_ALIASES", "closest"]

#: Words people write for units, and the unit mechc spells.
UNIT_ALIASES = {
    "millimeter": "mm", "millimeters": "mm", "millimetre": "mm", "millimetres": "mm",
    "centimeter": "cm", "centimeters": "cm", "centimetre": "cm", "centimetres": "cm",
    "meter": "m", "meters": "m", "metre": "m", "metres": "m", "in": "inch", "inches": "inch",
    "degree": "deg", "degrees": "deg", "radian": "rad", "radians": "rad", "revs": "rev",
    "revolution": "rev", "revolutions": "rev", "sec": "s", "secs": "s", "second": "s",
    "seconds": "s", "msec": "ms", "millisecond": "ms", "milliseconds": "ms",
}


def closest(name: str, candidates: Iterable[str], cutoff: float = 0.6) -> str | None:
    """The candidate ``name`` most likely meant: same letters in another case first, then a
    word that starts the same way, then the closest spelling."""
    pool = list(dict.fromkeys(candidates))
    if not pool:
        return None
    lowered = {c.lower(): c for c in pool}
    if name.lower() in lowered:
        return lowered[name.lower()]
    if name.lower() in UNIT_ALIASES and UNIT_ALIASES[name.lower()] in pool:
        return UNIT_ALIASES[name.lower()]
    guesses = difflib.get_close_matches(name, pool, n=3, cutoff=cutoff)
    if not guesses:
        return None
    # among near ties, prefer a shared beginning (`cosine` is `cos`, not `sin`)
    prefix = [g for g in guesses if name.lower().startswith(g.lower()) or
              g.lower().startswith(name.lower())]
    return (prefix or guesses)[0]
