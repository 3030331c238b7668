"""The user docs' examples (README.md and the site's pages, docs/*.md) run as written."""

import torch


def _block(marker: str) -> str:
    """The example after ``marker``, the same in README.md and the docs pages that have it (tests/doc_examples.py)."""
    from doc_examples import example_block

    return example_block(marker)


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


def _example(marker: str, lang: str) -> str:
    from doc_examples import example_block

    return example_block(marker, lang)


def _toml_block(marker: str) -> str:
    from doc_examples import example_block

    return example_block(marker, "toml")


def test_custom_builder_example_runs(scratch_registries, capsys):
    code = _block("<!-- example: custom-builder")
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    from sgbench.builders import BUILDERS

    assert "no-walls" in BUILDERS.names()
    obs, env = scope["obs"], scope["env"]
    tags = [n.tag for n in env.graph.nodes]
    assert not any("wall" in t for t in tags) and "bowl" in tags
    assert obs["graph"].shape == (32, 6 + 128) and int(obs["graph_mask"].sum()) == len(tags)
    assert capsys.readouterr().out.strip().startswith(f"(32, 134) {len(tags)}")
    env.close()


def test_custom_agent_example_is_evaluated(scratch_registries, tmp_path):
    from sgbench.evaluate import EvalConfig, evaluate

    exec(compile(_block("<!-- example: custom-agent"), "README.md", "exec"), {"__name__": "my_agents"})
    frame = evaluate(EvalConfig(task="pole", agent="goal-node", builder="ground-truth",
                                text_encoder="hashing", episodes=4, out=str(tmp_path)), progress=False,
                     log=lambda m: None)
    assert len(frame) == 4 and frame["builder"].iloc[0] == "ground-truth"  # it reads graphs
    assert frame["path_length"].sum() > 0  # it drove


def test_entry_point_groups_example_installs_a_package(scratch_registries, tmp_path, monkeypatch, capsys):
    """A package built from the README's own examples, declaring the README's entry points."""
    import importlib
    import sqlite3

    from sgbench.cli import main
    from sgbench.sim.spec import tomllib

    pkg = tmp_path / "site" / "my_package"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "encoders.py").write_text(_block("<!-- example: custom-encoder"))
    (pkg / "builders.py").write_text(_block("<!-- example: custom-builder").split("\nenv = ")[0])
    (pkg / "agents.py").write_text(_block("<!-- example: custom-agent"))
    groups = tomllib.loads(_toml_block("<!-- example: entry-points"))["project"]["entry-points"]
    assert set(groups) == {"sgbench.encoders", "sgbench.builders", "sgbench.agents"}
    dist = tmp_path / "site" / "my_package-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: my-package\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("".join(
        f"[{group}]\n" + "".join(f"{name} = {value}\n" for name, value in eps.items()) for group, eps in groups.items()))
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    importlib.invalidate_caches()
    from sgbench.agents import AGENTS
    from sgbench.builders import BUILDERS
    from sgbench.encoders import ENCODERS

    for registry in (AGENTS, BUILDERS, ENCODERS):
        monkeypatch.setattr(registry, "_entry_points_loaded", False)
        monkeypatch.setattr(registry, "_broken", {})
    assert main(["list", "agents"]) == 0 and main(["list", "builders"]) == 0 and main(["list", "encoders"]) == 0
    listed = capsys.readouterr().out
    for name in ("goal-node", "no-walls", "nearest-node"):
        assert name in listed
    assert "[entry point my-package]" in listed and "BROKEN" not in listed
    out = tmp_path / "out"
    assert main(["evaluate", "--task", "pole", "--agent", "goal-node", "--builder", "no-walls", "--episodes", "2",
                 "--text-encoder", "hashing", "--out", str(out), "--quiet"]) == 0
    plugins = sqlite3.connect(out / "records.sqlite").execute("SELECT plugins FROM runs").fetchone()[0]
    assert '"dist": "my-package"' in plugins and '"version": "0.1"' in plugins and "my_package.builders" in plugins


def test_python_api_example_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(_block("<!-- example: python-api"), "README.md", "exec"), scope)
    assert len(scope["frame"]) == 12 and scope["frame"]["success"].all()
    out = capsys.readouterr().out
    assert "SPL" in out and "| oracle | - | - |" in out
    assert (tmp_path / "runs" / "api" / "records.sqlite").exists()


def test_the_days_commands_parse_as_written():
    """Every command of the README's day parses (tests/test_plugin_day.py runs the day itself, small)."""
    import shlex

    from sgbench.cli import build_parser, parse_args

    block = _example("<!-- example: the day", "bash")
    commands = [shlex.split(c.split("#")[0].strip()) for c in block.replace("\\\n", " ").splitlines() if c.strip()]
    assert [c[0] for c in commands] == [".venv/bin/sgbench"] * 3
    for argv in commands:
        args = parse_args(build_parser(), argv[1:])
        assert callable(args.func)
    assert "my_enc.py:NearestNode" in block and "class NearestNode" in _block("<!-- example: custom-encoder")
