"""Named colours of task specs.

A task spec names colours in words (``color = "red"``) so that the text command
("the table by the blue wall") and the scene graph's node colour speak the same
language as the renderer. Values are linear RGBA in [0, 1].
"""

from __future__ import annotations

PALETTE: dict[str, tuple[float, float, float, float]] = {
    "red": (0.80, 0.08, 0.08, 1.0),
    "black": (0.04, 0.04, 0.04, 1.0),
    "white": (0.92, 0.92, 0.90, 1.0),
    "blue": (0.10, 0.25, 0.80, 1.0),
    "green": (0.10, 0.60, 0.20, 1.0),
    "yellow": (0.90, 0.80, 0.10, 1.0),
    "orange": (0.95, 0.45, 0.05, 1.0),
    "purple": (0.45, 0.15, 0.60, 1.0),
    "grey": (0.45, 0.45, 0.45, 1.0),
    "light-grey": (0.72, 0.72, 0.70, 1.0),
    "wood": (0.55, 0.36, 0.20, 1.0),
    "silver": (0.75, 0.75, 0.78, 1.0),
}


def rgba(name: str) -> tuple[float, float, float, float]:
    """RGBA of a palette colour; ``KeyError`` naming the valid colours otherwise."""
    try:
        return PALETTE[name]
    except KeyError:
        raise KeyError(f"unknown colour {name!r}; known colours: {', '.join(sorted(PALETTE))}") from None
