"""The dance genres a user can ask for: their names, the datasets' codes, and the networks' index.

Fourteen genres: the ten street genres of AIST++ and the four ballroom genres of Dance with
Melody. A name is case-insensitive, and the datasets' codes (``BR`` ... ``WA``, AIST++'s ``gBR``
spelling too, and ``C R T W``) are aliases. The networks see a genre as its place in
:data:`GENRES`; :data:`AUTO` is the extra slot of "no genre asked" (the music decides,
docs/design/genres.md).
"""

from __future__ import annotations

from .errors import ConfigError, shown

#: The genre names, in the networks' order (ModelConfig.genres counts them).
GENRES: tuple[str, ...] = (
    "break", "house", "ballet-jazz", "street-jazz", "krump", "la-hiphop", "lock", "middle-hiphop",
    "pop", "waack", "cha-cha", "rumba", "tango", "waltz",
)
#: The datasets' codes of each genre: AIST++'s (``gBR`` is read as ``BR``) and Dance with Melody's.
CODES: dict[str, str] = {
    "BR": "break", "HO": "house", "JB": "ballet-jazz", "JS": "street-jazz", "KR": "krump",
    "LH": "la-hiphop", "LO": "lock", "MH": "middle-hiphop", "PO": "pop", "WA": "waack",
    "C": "cha-cha", "R": "rumba", "T": "tango", "W": "waltz",
}
#: The networks' index of "no genre asked".
AUTO = len(GENRES)
#: What the metadata says when no genre was asked.
AUTO_NAME = "auto"

_ALIASES: dict[str, str] = {
    **{name: name for name in GENRES},
    **{code.lower(): name for code, name in CODES.items()},
    **{f"g{code.lower()}": name for code, name in CODES.items() if len(code) == 2},
}


def parse_genre(value: object, *, what: str = "genre") -> str:
    """The genre name of ``value`` (a name or a code, any case); one line listing the valid
    names otherwise (ConfigError)."""
    if isinstance(value, str):
        name = _ALIASES.get(value.strip().lower())
        if name is not None:
            return name
    raise ConfigError(f"{what} {shown(value, 60)}: unknown; expected one of {' '.join(GENRES)} "
                      f"(or a code: {' '.join(CODES)})")


def metadata_genre(metadata: object) -> str | None:
    """The genre a dance's metadata names (its ``genre``), None for "auto", none or anything
    that is not a genre (a crafted file's metadata is not trusted)."""
    if not isinstance(metadata, dict) or "genre" not in metadata:
        return None
    try:
        return parse_genre(metadata["genre"])
    except ConfigError:
        return None


def genre_index(name: str | None) -> int:
    """The networks' index of a genre name (:func:`parse_genre`), :data:`AUTO` for None."""
    return AUTO if name is None else GENRES.index(parse_genre(name))
