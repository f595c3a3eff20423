"""Training throughput: skatesim's rsl_rl PPO beside Stable-Baselines3 PPO on the
same Gymnasium env (same 2 x 64 tanh network, same number of environments),
env steps per second as a ratio measured in one run.

    python benchmarks/throughput_vs_sb3.py [--envs 64] [--steps 65536]

Goal (issue 6): skatesim at least 2x.
"""
from __future__ import annotations

import argparse
import json
import tempfile
import time


def main() -> None:
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    import skatesim
    from skatesim.envs.config import EnvConfig
    from skatesim.train.ppo.config import TrainConfig
    from skatesim.train.ppo.training import train

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--steps", type=int, default=65536)
    args = ap.parse_args()
    skatesim.register_envs()
    torch.set_num_threads(2)

    with tempfile.TemporaryDirectory() as tmp:
        # both libraries on the same 2 torch threads, as this ratio was first measured (skatesim's own
        # default is 1: benchmarks/bench_threads.py)
        cfg = TrainConfig(env=EnvConfig(num_envs=args.envs), total_steps=args.steps, save_interval=10_000,
                          torch_threads=2)
        t0 = time.perf_counter()
        train(cfg, f"{tmp}/rsl", quiet=True)
        rsl_rate = cfg.iterations * cfg.steps_per_iteration / (time.perf_counter() - t0)

    venv = make_vec_env("skatesim/SkateStraight-SS-v0", n_envs=args.envs, seed=0)
    n_steps = max(1, 2048 // args.envs)
    model = PPO("MlpPolicy", venv, n_steps=n_steps, batch_size=512, n_epochs=4, learning_rate=3e-4,
                policy_kwargs=dict(net_arch=[64, 64], activation_fn=torch.nn.Tanh), device="cpu", seed=0)
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.steps)
    sb3_rate = model.num_timesteps / (time.perf_counter() - t0)
    venv.close()
    print(f"skatesim rsl_rl PPO: {rsl_rate:,.0f} env steps/s")
    print(f"Stable-Baselines3 PPO ({args.envs} DummyVecEnv envs): {sb3_rate:,.0f} env steps/s")
    print(f"ratio skatesim / SB3: {rsl_rate / sb3_rate:.2f}")
    print(json.dumps({"envs": args.envs, "steps": args.steps, "skatesim_steps_per_s": round(rsl_rate),
                      "sb3_steps_per_s": round(sb3_rate), "ratio": round(rsl_rate / sb3_rate, 3)}))


if __name__ == "__main__":
    main()
