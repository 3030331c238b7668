"""Which ManiSkill simulation backend a sgbench environment can run on, checked up front.

A sgbench task is one environment per process on PhysX's CPU backend: its collision check
reads ``scene.px.get_contacts()``, which PhysX's GPU system does not have, and its episode
logic is not batched. (Not run on a GPU machine: none was available when this was written.)

ManiSkill's own answer to ``sim_backend="physx_cuda"`` on a machine without a GPU is a
traceback that ends in ``RuntimeError: failed to find device "cuda"``;
:func:`check_sim_backend` says what is wrong and what to use instead, in one line.
"""

from __future__ import annotations

_ALIASES = {"cpu": "physx_cpu", "physx_cpu": "physx_cpu", "cuda": "physx_cuda", "gpu": "physx_cuda",
            "physx_cuda": "physx_cuda"}


class SimBackendError(ValueError):
    """A simulation backend this machine or this task cannot run."""


def check_sim_backend(sim_backend: str = "auto", num_envs: int = 1) -> str:
    """The PhysX backend ManiSkill will use (``physx_cpu`` or ``physx_cuda``), after checking it.

    :raises SimBackendError: an unknown backend name, more than one environment per
        process, or ``physx_cuda`` (without CUDA: says so; with it: CPU backend only).
    """
    if not isinstance(num_envs, int) or isinstance(num_envs, bool) or num_envs != 1:
        raise SimBackendError(f"num_envs={num_envs!r}: a sgbench task runs one environment per process "
                              f"(num_envs=1); for more, use vector environments across processes, e.g. "
                              f"gym.make_vec(id, num_envs=N, vectorization_mode='async')")
    name = str(sim_backend)
    base = name.partition(":")[0]
    if base == "auto":
        resolved = "physx_cpu"
    elif base in _ALIASES:
        resolved = _ALIASES[base]
    elif base.startswith("cuda"):
        resolved = "physx_cuda"
    else:
        raise SimBackendError(f"unknown sim_backend {name!r}; valid: auto, physx_cpu (cpu), physx_cuda (cuda, gpu)")
    if resolved == "physx_cuda":
        import torch

        if not torch.cuda.is_available():
            raise SimBackendError(f"sim_backend={name!r} needs an NVIDIA GPU with CUDA, and none is available "
                                  f"here (torch.cuda.is_available() is False): use sim_backend='physx_cpu'")
        # PhysX's GPU system has no get_contacts(), which the collision check reads every step
        raise SimBackendError(f"sim_backend={name!r}: sgbench's tasks run on PhysX's CPU backend only (their "
                              f"collision check reads CPU contact reports): use sim_backend='physx_cpu', and "
                              f"vector environments across processes for more")
    return resolved
