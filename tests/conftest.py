import os

import pytest

os.environ.setdefault("LP_NUM_THREADS", "1")
# tests generate their layouts (the store's own tests turn it on in a temporary folder)
os.environ["SGBENCH_LAYOUT_STORE"] = "off"


@pytest.fixture
def scratch_registries(monkeypatch):
    """Plugins a test registers are gone after it: other tests see only the real ones."""
    from sgbench.agents import AGENTS
    from sgbench.builders import BUILDERS
    from sgbench.encoders import ENCODERS
    from sgbench.text import TEXT_ENCODERS

    for registry in (AGENTS, BUILDERS, ENCODERS, TEXT_ENCODERS):
        monkeypatch.setattr(registry, "_entries", dict(registry._entries))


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
