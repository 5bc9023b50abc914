"""The SAR Gymnasium env, its vectorised twin, and (in other modules) the digital mind and A2C.

Importing this package registers ``causalbench_sar/SearchAndRescue-v0``:
``gymnasium.make(ENV_ID, **options)`` gives ``env.SearchAndRescueEnv`` and
``gymnasium.make_vec(ENV_ID, num_envs, **options)`` gives the natively vectorised
``vec_env.SearchAndRescueVectorEnv``; ``vec_env.SearchAndRescueVecEnv`` is the same batch as a
Stable-Baselines3 ``VecEnv``. Entry points are strings, so neither module (nor
stable_baselines3) is imported until an env is made.
"""
from gymnasium.envs.registration import register, registry

ENV_ID = "causalbench_sar/SearchAndRescue-v0"

if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="causalbench_sar.rl.env:SearchAndRescueEnv",
        vector_entry_point="causalbench_sar.rl.vec_env:SearchAndRescueVectorEnv",
    )

__all__ = ["ENV_ID"]
