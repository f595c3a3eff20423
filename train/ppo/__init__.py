"""PPO on the skating envs: rsl_rl's runner and logger extended, its config, the ternary action distribution, weight averaging, loading a trained policy."""
