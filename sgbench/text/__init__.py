"""Text encoders: turn a tag or a command into a fixed-size, L2-normalised embedding.

Registered in :data:`TEXT_ENCODERS` (entry-point group ``sgbench.text_encoders``).
A text encoder has ``dim`` (int) and ``encode(texts: list[str]) -> np.ndarray``
of shape (len(texts), dim), dtype float32.
"""

from __future__ import annotations

from sgbench.registry import Registry

TEXT_ENCODERS: Registry = Registry("text encoder", group="sgbench.text_encoders")

DEFAULT_TEXT_ENCODER = "minilm"
"""The real all-MiniLM-L6-v2 sentence model, shipped inside a PyPI package (offline)."""


def register_text_encoder(name: str, **kwargs):
    return TEXT_ENCODERS.register(name, **kwargs)


def make_text_encoder(name: str, **options):
    """Build the text encoder registered as ``name`` (or a ``module:attr``)."""
    return TEXT_ENCODERS.get(name)(**options)


# Register the built-ins. minilm and clip import torch / sentence-transformers / open_clip
# only when a model is loaded, so this import stays fast.
from sgbench.text import clip, hashing, minilm  # noqa: E402,F401
