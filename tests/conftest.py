import os

import pytest

os.environ.setdefault("LP_NUM_THREADS", "1")
# tests generate their layouts (the store's own tests turn it on in a temporary folder)
os.environ["SGBENCH_LAYOUT_STORE"] = "off"


@pytest.fixture(autouse=True)
def scratch_registries(monkeypatch):
    """Plugins a test registers (a decorator, ``--plugin``, ``SGBENCH_PLUGINS``) are gone after it:
    every test sees only the real ones, whichever tests ran before it in its process."""
    import os

    from sgbench.agents import AGENTS
    from sgbench.builders import BUILDERS
    from sgbench.encoders import ENCODERS
    from sgbench.registry import PLUGINS_ENV
    from sgbench.text import TEXT_ENCODERS

    for registry in (AGENTS, BUILDERS, ENCODERS, TEXT_ENCODERS):
        monkeypatch.setattr(registry, "_entries", dict(registry._entries))
    plugins = os.environ.pop(PLUGINS_ENV, None)  # `main(["--plugin", ...])` in a test sets it for its workers
    yield
    os.environ.pop(PLUGINS_ENV, None)
    if plugins is not None:
        os.environ[PLUGINS_ENV] = plugins


@pytest.fixture(scope="session")
def make_env():
    """Build NavigationGymEnvs, closed at the end of the session (one render device per process)."""
    from sgbench.sim.gym_env import NavigationGymEnv

    made = []

    def make(task="pole", track="state", text_encoder="hashing", **kwargs):
        env = NavigationGymEnv(task=task, track=track, text_encoder=text_encoder, **kwargs)
        made.append(env)
        return env

    yield make
    for env in made:
        env.close()
