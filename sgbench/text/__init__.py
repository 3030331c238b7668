"""Text encoders: turn a tag or a command into a fixed-size, L2-normalised embedding.

Registered in :data:`TEXT_ENCODERS` (entry-point group ``sgbench.text_encoders``).
A text encoder has ``dim`` (int) and ``encode(texts: list[str]) -> np.ndarray``
of shape (len(texts), dim), dtype float32.
"""

from __future__ import annotations

from sgbench.registry import Registry

TEXT_ENCODERS: Registry = Registry("text encoder", group="sgbench.text_encoders")


def register_text_encoder(name: str, **kwargs):
    return TEXT_ENCODERS.register(name, **kwargs)


def make_text_encoder(name: str, **options):
    """Build the text encoder registered as ``name`` (or a ``module:attr``)."""
    return TEXT_ENCODERS.get(name)(**options)


from sgbench.text import hashing  # noqa: E402,F401  (registers the built-ins)
