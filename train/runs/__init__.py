"""Run directories: the lock, atomic writes, config.yaml and progress.csv, checkpoints (load, check, resolve), random-stream state, the software environment."""
