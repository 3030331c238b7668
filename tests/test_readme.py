"""The README's examples run as written."""

import re
from pathlib import Path

import torch

README = Path(__file__).resolve().parents[1] / "README.md"


def _block(marker: str) -> str:
    text = README.read_text()
    match = re.search(re.escape(marker) + r".*?```python\n(.*?)```", text, re.S)
    assert match, f"README has no python block after {marker!r}"
    return match.group(1)


def test_custom_encoder_example_runs_and_is_short(scratch_registries):
    code = _block("<!-- example: custom-encoder")
    assert len(code.strip().splitlines()) < 30
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    from sgbench.encoders import ENCODERS

    assert "nearest-node" in ENCODERS.names()
    enc = scope["encoder"]
    nodes = torch.zeros(1, 2, 6 + 128)
    nodes[0, 0, 3:5] = torch.tensor([3.0, 1.0])  # a node 2 m ahead of a robot at (1, 1) facing +x
    nodes[0, 1, 3:5] = torch.tensor([6.0, 5.0])
    out = enc(nodes, torch.ones(1, 2), torch.zeros(1, 128), torch.tensor([[1.0, 1.0, 0.0]]))
    assert torch.allclose(out[0, :3], torch.tensor([2.0, 0.0, 1.0]), atol=1e-5)


def test_sb3_example_builds_a_model(make_env, scratch_registries):
    scope: dict = {}
    exec(compile(_block("<!-- example: custom-encoder"), "README.md", "exec"), scope)  # registers nearest-node
    code = _block("`sgbench.wrappers.SceneGraphObservation` (which adds the episode's graph)")
    exec(compile(code, "README.md", "exec"), scope)
    model = scope["model"]
    obs, _ = scope["env"].reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (2,)
    scope["env"].close()
