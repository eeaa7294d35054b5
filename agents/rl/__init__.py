"""Learning under a filter (the ``rl`` extra): the tasks, PPO and its training stack, the
safety callbacks, safe RL (penalty, PPO-Lagrangian) and the names and files of a run."""
