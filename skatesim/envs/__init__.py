"""Skating environments: the numpy batch core, rsl_rl's VecEnv, and Gymnasium's Env."""
