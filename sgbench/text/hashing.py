"""A deterministic text encoder with no weights, for tests and minimal installs."""

from __future__ import annotations

import hashlib
import re

import numpy as np

from sgbench.text import register_text_encoder

_TOKEN = re.compile(r"[a-z0-9]+")


@register_text_encoder("hashing")
class HashingTextEncoder:
    """Feature hashing of words and word pairs into signed buckets (no weights, deterministic).

    Texts that share words get similar embeddings; the same text always gets the same
    embedding, on any machine. Output is L2-normalised float32 of shape (n, dim).
    """

    def __init__(self, dim: int = 128):
        if dim < 2:
            raise ValueError(f"hashing text encoder: dim must be >= 2, got {dim}")
        self.dim = int(dim)
        self._cache: dict[str, np.ndarray] = {}

    def _embed(self, text: str) -> np.ndarray:
        vec = np.zeros(self.dim, dtype=np.float64)
        words = _TOKEN.findall(text.lower())
        features = words + [f"{a}_{b}" for a, b in zip(words, words[1:])]
        for feat in features:
            h = int.from_bytes(hashlib.blake2b(feat.encode(), digest_size=8).digest(), "little")
            vec[h % self.dim] += 1.0 if (h >> 32) & 1 else -1.0
        norm = np.linalg.norm(vec)
        return (vec / norm if norm > 0 else vec).astype(np.float32)

    def encode(self, texts: list[str]) -> np.ndarray:
        out = np.empty((len(texts), self.dim), dtype=np.float32)
        for i, text in enumerate(texts):
            if text not in self._cache:
                self._cache[text] = self._embed(text)
            out[i] = self._cache[text]
        return out
