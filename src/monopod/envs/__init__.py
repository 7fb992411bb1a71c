"""Gymnasium environments of the monopod (the optional extra ``monopod[envs]``).

``import monopod.envs`` registers ``monopod/Hopper-v0`` with Gymnasium (``import monopod``
alone does not import Gymnasium):

    import gymnasium, monopod.envs
    env = gymnasium.make("monopod/Hopper-v0", sigma_cm=1.0, slope_deg=5.0)
    envs = gymnasium.make_vec("monopod/Hopper-v0", num_envs=16)   # one compiled batch

Observation, action, reward and termination: `monopod.envs.hopper` and docs/envs.md. The
batch engine `HopperBatch` (many robots in one compiled call) needs no Gymnasium; the ready
policies are in `monopod.envs.policies`.
"""

from __future__ import annotations

import importlib

from ..errors import MonopodError

ENV_ID = "monopod/Hopper-v0"

_LAZY = {
    "HopperBatch": "batch", "HopperConfig": "batch", "OBS_NAMES": "batch",
    "MonopodHopperEnv": "hopper", "MonopodHopperVectorEnv": "vector",
    "paper_policy": "policies", "raibert_policy": "policies",
}
__all__ = ["ENV_ID", "register", *_LAZY]


def register() -> None:
    """Register ``monopod/Hopper-v0`` (and its vector entry point) with Gymnasium; done on
    import when Gymnasium is installed, harmless to repeat."""
    try:
        import gymnasium
    except ImportError:
        raise MonopodError("the environments need Gymnasium: pip install 'monopod[envs]'"
                           ) from None
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="monopod.envs.hopper:MonopodHopperEnv",
                           vector_entry_point="monopod.envs.vector:MonopodHopperVectorEnv")


try:
    register()
except MonopodError:  # Gymnasium missing: the batch API still works
    pass


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(name)
