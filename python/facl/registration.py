"""The pursuit games' Gymnasium ids, registered when ``facl.envs`` is imported: Gymnasium 1.x
loads no plugins of its own, so an id names the module first,
``gymnasium.make_vec("facl.envs:facl/PursuitEvasion1v3-v0", num_envs=4096)``, or the caller
imports ``facl.envs``."""

ENV_IDS = {
    "facl/PursuitEvasion1v1-v0": "pursuit_1v1",
    "facl/PursuitEvasion1v2-v0": "pursuit_1v2",
    "facl/PursuitEvasion1v3-v0": "pursuit_1v3",
}


def register():
    """Registers every id of ``ENV_IDS`` (its task built in): one game, or ``num_envs`` as one
    ``VectorEnv`` stepped by the engine."""
    import gymnasium

    for env_id, config in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                env_id,
                entry_point="facl.envs:PursuitEvasionEnv",
                vector_entry_point="facl.envs:PursuitEvasionVectorEnv",
                kwargs={"config": config},
                disable_env_checker=True,
            )
