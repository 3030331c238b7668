import os

import pytest

os.environ.setdefault("LP_NUM_THREADS", "1")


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
