"""Deep-RL baselines: stable-baselines3 (DQN, PPO, SAC, TD3) on the Gymnasium environment.

A layer above :mod:`kitetow.vector_env` (it may import it, :mod:`kitetow.env`,
:mod:`kitetow.rl`, :mod:`kitetow.runs` and :mod:`kitetow.config`): :mod:`~kitetow.deeprl.algos`
(the algorithms, imported lazily), :mod:`~kitetow.deeprl.envs` (the one function that builds
the training environments: the compiled SB3 ``VecEnv``), :mod:`~kitetow.deeprl.runs` (run directories with checkpoints and
resume) and :mod:`~kitetow.deeprl.evaluate` (the test episodes of the tabular evaluation,
flown by a trained model). torch and stable-baselines3 are the optional extra ``deeprl``
(``pip install 'kitetow[deeprl]'``); importing this package does not import them.
"""
