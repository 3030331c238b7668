"""CLIP text embeddings from an open_clip model and a checkpoint file you provide.

No weights can be downloaded, so there is no default checkpoint: pass ``checkpoint`` (a
``.pt`` / ``.bin`` / ``.safetensors`` file holding an open_clip state dict, as written by
``torch.save(model.state_dict(), path)`` or by open_clip training). The architecture is an
open_clip model name (``model="ViT-B-32"``) or a custom config file (``model_config=``).
``open_clip`` and ``torch`` are imported only when an encoder is built, so importing
:mod:`sgbench.text` stays fast. Needs the ``clip`` extra (``pip install sgbench[clip]``).

open_clip imports torchvision, which must be built for the installed torch: PyPI's torchvision
wheels are CUDA builds that fail to import beside a CPU-only torch from the PyTorch index
(``RuntimeError: operator torchvision::nms does not exist``); use the matching torchvision
from the same index as torch (e.g. ``torchvision==0.28.0`` for ``torch==2.13.0+cpu``).
"""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path

import numpy as np

from sgbench.text import register_text_encoder

DEFAULT_MODEL = "ViT-B-32"

# Loaded (model, tokenizer, dim) per (architecture, config, checkpoint file version, device).
_LOADED: dict[tuple, tuple] = {}
_LOADED_LOCK = threading.Lock()
_ADDED_CONFIGS: set[str] = set()  # model_config paths already given to open_clip.add_model_config


def _import_open_clip():
    os.environ.setdefault("HF_HUB_OFFLINE", "1")  # open_clip must never fetch anything
    try:
        import open_clip
    except Exception as exc:  # ImportError, or a torchvision that fails to import (RuntimeError)
        raise ImportError(
            "clip text encoder needs open_clip (pip install 'sgbench[clip]', i.e. open_clip_torch "
            f"with a torchvision built for the installed torch): {type(exc).__name__}: {exc}") from exc
    return open_clip


def _check_config_file(path: Path) -> None:
    try:
        cfg = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ValueError(f"clip text encoder: model_config {str(path)!r} is not a readable JSON file: {exc}") from exc
    missing = [k for k in ("embed_dim", "vision_cfg", "text_cfg") if not isinstance(cfg, dict) or k not in cfg]
    if missing:
        raise ValueError(f"clip text encoder: model_config {str(path)!r} is not an open_clip model config "
                         f"(missing {', '.join(missing)})")


def _check_texts(texts: list) -> None:
    bad = next((t for t in texts if not isinstance(t, str)), None)
    if bad is not None:
        raise TypeError(f"clip text encoder: encode() takes a list of str, got an item of type "
                        f"{type(bad).__name__}: {bad!r}")


@register_text_encoder("clip")
class ClipTextEncoder:
    """The text tower of an open_clip CLIP model, with weights from a local checkpoint file.

    ``dim`` is the model's joint embedding width (``embed_dim`` of its config: 512 for
    ViT-B-32). Output rows are L2-normalised float32 of shape (n, dim); embeddings are
    cached per text. The model is loaded when the encoder is built (so a wrong checkpoint
    fails at once) and shared between encoders with the same options in one process.

    :param checkpoint: path of the open_clip state dict to load (required; there is no default).
    :param model: open_clip architecture name (``"ViT-B-32"``, ``"ViT-L-14"``, ...). Defaults
        to ``"ViT-B-32"``, or to the name of ``model_config`` when that is one JSON file.
    :param model_config: optional JSON model config file (or folder of them) to register with
        ``open_clip.add_model_config``; a file named ``tiny.json`` defines the model ``"tiny"``.
    :param device: torch device (``"cpu"`` by default).
    :param batch_size: texts per forward pass.
    """

    def __init__(self, checkpoint: str | os.PathLike | None = None, model: str | None = None,
                 model_config: str | os.PathLike | None = None, device: str = "cpu", batch_size: int = 64):
        if checkpoint is None or str(checkpoint) == "":
            raise ValueError(
                "clip text encoder: the 'checkpoint' option is required (path to an open_clip state dict "
                "file, e.g. checkpoint='/path/to/ViT-B-32.pt'); no default weights are available offline")
        if int(batch_size) < 1:
            raise ValueError(f"clip text encoder: batch_size must be >= 1, got {batch_size}")
        ckpt = Path(checkpoint).expanduser()
        if not ckpt.is_file():
            raise FileNotFoundError(f"clip text encoder: checkpoint file {str(ckpt)!r} does not exist "
                                    "(option 'checkpoint')")
        self.checkpoint = str(ckpt.resolve())

        cfg_path = None
        if model_config is not None:
            cfg_path = Path(model_config).expanduser().resolve()
            if cfg_path.is_file():
                _check_config_file(cfg_path)
            elif not cfg_path.is_dir():
                raise FileNotFoundError(f"clip text encoder: model_config {str(cfg_path)!r} does not exist "
                                        "(option 'model_config': a JSON file or a folder of them)")
        if model is None:
            model = cfg_path.stem if cfg_path is not None and cfg_path.is_file() else DEFAULT_MODEL
        self.model_name = str(model)
        self.model_config = str(cfg_path) if cfg_path is not None else None
        self.device = str(device)
        self.batch_size = int(batch_size)

        self._model, self._tokenizer, self.dim = self._load()
        self._cache: dict[str, np.ndarray] = {}

    def _load(self):
        stat = os.stat(self.checkpoint)
        key = (self.model_name, self.model_config, self.checkpoint, stat.st_mtime_ns, stat.st_size, self.device)
        with _LOADED_LOCK:
            if key not in _LOADED:
                _LOADED[key] = self._build()
            return _LOADED[key]

    def _build(self):
        open_clip = _import_open_clip()
        import torch

        if self.model_config is not None and self.model_config not in _ADDED_CONFIGS:
            open_clip.add_model_config(self.model_config)
            _ADDED_CONFIGS.add(self.model_config)
        cfg = open_clip.get_model_config(self.model_name)
        if cfg is None:
            known = open_clip.list_models()
            hint = ", ".join(known[:8]) + (", ..." if len(known) > 8 else "")
            raise ValueError(f"clip text encoder: unknown open_clip model {self.model_name!r} (option 'model'); "
                             f"known: {hint} ({len(known)} in all), or give a config file with 'model_config'")
        dim = int(cfg["embed_dim"])

        # open_clip builds the architecture and loads the file itself (strictly: every key and shape
        # must match); pretrained_text=False keeps it from fetching HF text-tower weights first.
        try:
            model = open_clip.create_model(self.model_name, pretrained=self.checkpoint, device=self.device,
                                           pretrained_image=False, pretrained_text=False)
        except Exception as exc:  # unreadable file, not a state dict, or keys/shapes that do not match
            message = str(exc).strip()
            if len(message) > 2000:
                message = message[:2000] + " ..."
            raise ValueError(f"clip text encoder: cannot load checkpoint {self.checkpoint!r} (option "
                             f"'checkpoint') into open_clip model {self.model_name!r} (option 'model'): "
                             f"{type(exc).__name__}: {message}") from exc
        # Only the text tower is used: drop the vision tower to free its memory.
        model.visual = torch.nn.Identity()
        model.eval()
        tokenizer = open_clip.get_tokenizer(self.model_name)
        return model, tokenizer, dim

    def _embed(self, texts: list[str]) -> np.ndarray:
        import torch

        chunks = []
        with torch.inference_mode():
            for start in range(0, len(texts), self.batch_size):
                tokens = self._tokenizer(texts[start:start + self.batch_size]).to(self.device)
                features = self._model.encode_text(tokens).float()
                chunks.append(torch.nn.functional.normalize(features, dim=-1).cpu().numpy())
        vectors = np.concatenate(chunks).astype(np.float32, copy=False)
        if vectors.shape != (len(texts), self.dim):
            raise RuntimeError(f"clip text encoder: model {self.model_name!r} gave embeddings of shape "
                               f"{vectors.shape}, expected {(len(texts), self.dim)}")
        return vectors

    def encode(self, texts: list[str]) -> np.ndarray:
        """Embed ``texts``: float32 array of shape (len(texts), dim), rows of unit L2 norm."""
        texts = list(texts)
        _check_texts(texts)
        missing = list(dict.fromkeys(t for t in texts if t not in self._cache))
        if missing:
            for text, vec in zip(missing, self._embed(missing)):
                self._cache[text] = vec
        out = np.empty((len(texts), self.dim), dtype=np.float32)
        for i, text in enumerate(texts):
            out[i] = self._cache[text]
        return out
