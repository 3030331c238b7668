"""Generating the v2 layouts a training run's coming episodes will draw, ahead of need, in another process.

Every reset of a protocol-v2 training draws a train layout, and generating one takes a
fraction of a second to a second (:func:`sgbench.sim.layouts.make_layout`); with a cold
layout store the training would wait for each at its reset. The layout an episode draws
follows from the run's seed and the episode's index alone (:func:`episode_layout`), so a
helper process generates the next ``lead`` episodes' layouts into the disk store
(:mod:`sgbench.sim.layout_store`) while the training steps, and the training's resets read
them back. The layouts are the very same (each id is generated from its own seed); a
layout the helper has not reached yet is generated at the reset as before, and the helper
skips the episodes the training has reached. Nothing runs where the store is off.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time

import numpy as np

LEAD = 64
"""Episodes ahead of the training's current one whose layouts the helper keeps generated."""


def reset_seed(seed: int, episode_index: int) -> int:
    """The seed of episode ``episode_index``'s reset in a run seeded ``seed``
    (:class:`sgbench.curriculum.CurriculumWrapper`)."""
    return int(np.random.SeedSequence([int(seed), int(episode_index)]).generate_state(1)[0] & 0x7FFFFFFF)


def episode_layout(seed: int, episode_index: int, split: str = "train") -> int:
    """The layout id episode ``episode_index`` of a v2 training run seeded ``seed`` draws: its reset
    seed gives the Gymnasium env's episode seed (:meth:`NavigationGymEnv.reset`), whose ManiSkill
    episode generator draws the id first (:meth:`SceneGraphNavEnv._initialize_episode`)."""
    from gymnasium.utils import seeding

    from sgbench.sim.layouts import LAYOUT_SPLITS

    generator, _ = seeding.np_random(reset_seed(seed, episode_index))
    episode_seed = int(generator.integers(0, 2**31 - 1))
    start, stop = LAYOUT_SPLITS[split]
    return int(np.random.RandomState(episode_seed).randint(start, stop))


def _work(task: str, protocol: int, split: str, seed: int, reached, parent: int, lead: int) -> None:
    """The helper: keep episodes (reached, reached + lead] generated; stop with the parent."""
    from sgbench.sim import layout_store
    from sgbench.sim.layouts import make_layout
    from sgbench.sim.tasks import get_task_spec

    spec = get_task_spec(task, protocol)
    done = -1  # the last episode whose layout is in the store
    while os.getppid() == parent:
        current = reached.value
        done = max(done, current)
        if done >= current + lead:
            time.sleep(0.05)
            continue
        done += 1
        layout = episode_layout(seed, done, split)
        if layout_store.load(spec.content_hash, layout) is None:
            make_layout(spec, layout)  # saves it to the store


class LayoutPrefetcher:
    """A helper process generating the layouts of the episodes after ``episode_index`` of the v2
    task ``task`` (``protocol``, ``split``) for the run seeded ``seed``; :meth:`reached` tells it
    where the training is, :meth:`close` stops it (as does the training process's end)."""

    def __init__(self, task: str, protocol: int, seed: int, episode_index: int = 0, split: str = "train",
                 lead: int = LEAD):
        ctx = mp.get_context("spawn")  # the training process holds SAPIEN and torch: no fork
        self._reached = ctx.Value("q", int(episode_index) - 1, lock=False)
        self._process = ctx.Process(target=_work, args=(task, int(protocol), split, int(seed), self._reached,
                                                        os.getpid(), int(lead)),
                                    daemon=True, name="sgbench-layout-prefetch")
        self._process.start()

    def reached(self, episode_index: int) -> None:
        """The training resets episode ``episode_index`` now (it generates that one itself if need be)."""
        self._reached.value = int(episode_index)

    def close(self) -> None:
        if self._process is not None and self._process.is_alive():
            self._process.terminate()
            self._process.join(timeout=5)
        self._process = None

    @staticmethod
    def wanted(task_spec) -> bool:
        """Whether a run on ``task_spec`` draws layouts that a helper can generate ahead: a v2 task
        with the layout store on."""
        from sgbench.sim import layout_store

        return task_spec.has_layouts and layout_store.store_root() is not None


def prefetching(env, prefetcher: LayoutPrefetcher):
    """``env`` (a :class:`sgbench.curriculum.CurriculumWrapper` or a wrapper of one) telling ``prefetcher``
    each episode it resets, and closing it with the env."""
    import gymnasium as gym

    class Prefetching(gym.Wrapper):
        def reset(self, **kwargs):
            prefetcher.reached(self.env.get_wrapper_attr("episode_index"))
            return self.env.reset(**kwargs)

        def close(self):
            prefetcher.close()
            super().close()

    return Prefetching(env)
