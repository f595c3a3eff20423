"""Evaluate a policy (or the open-loop gait) for whole episodes and report figures.

Each environment of a batch contributes its first episode only, so a batch of
k environments gives exactly k episodes with the same randomisation stream for
every controller evaluated with the same seed.
"""
from __future__ import annotations

import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skatesim.envs.batch import SkateBatchEnv
from skatesim.envs.config import EnvConfig
from skatesim.gait import OpenLoopGait
from skatesim.ik import make_ik
from skatesim.tasks import task_type
from skatesim.terrain import load_terrain_set
from skatesim.train.ppo.config import TrainConfig


# what a policy's training config randomised or shaped that its evaluation does not: evaluations
# run the nominal dynamics, the terrain amplitude is the evaluation's own (no curriculum), returns
# stay progress only and success is the task's own circle (the paper's 0.2 m), so every recipe is
# judged alike whatever circle its training episodes ended in (recipe 'staged-tight')
TRAINING_ONLY = {"mass_scale_range": None, "gain_scale_range": None, "amplitude_curriculum_steps": 0,
                 "success_bonus": 0.0, "success_radius": EnvConfig.__dataclass_fields__["success_radius"].default}


@dataclass
class Episode:
    """One finished episode: return, length, end position, outcome, forward speed (m/s),
    for a task with a goal the closest the body came to it (m, horizontal; None otherwise),
    and whether the body ended off the height field (its episode's shift applied; False on
    flat ground, which has no edge): a policy that skates past its goal and on off the
    terrain's far edge ends "fell", having never fallen on the terrain. A diverged episode
    (the env core's divergence guard reset it) carries the core's reason; its end position
    and speed are the blown-up state's, kept but left out of every mean speed; it is not "fell"."""
    ret: float
    length: int
    end_position: list
    success: bool
    fell: bool
    forward_speed_mps: float
    closest_goal_distance: float | None = None
    off_terrain: bool | None = None
    diverged: bool = False
    divergence: str | None = None  # why, as the env core's warning words it

    def to_dict(self) -> dict:
        """The episode as a JSON-ready dict."""
        return {"return": self.ret, "length": self.length, "end_position": self.end_position,
                "success": self.success, "fell": self.fell, "forward_speed_mps": self.forward_speed_mps,
                "closest_goal_distance": self.closest_goal_distance, "off_terrain": self.off_terrain,
                "diverged": self.diverged, "divergence": self.divergence}

    @classmethod
    def from_dict(cls, d: dict) -> "Episode":
        """The episode :meth:`to_dict` wrote (shards of one evaluation are merged from these;
        evaluations written before the closest distance, the terrain edge or divergence was
        recorded lack it: None, None, not diverged)."""
        return cls(d["return"], d["length"], d["end_position"], d["success"], d["fell"], d["forward_speed_mps"],
                   d.get("closest_goal_distance"), d.get("off_terrain"), bool(d.get("diverged", False)),
                   d.get("divergence"))


def off_height_field(terrain, xy) -> bool:
    """True where terrain coordinates ``xy`` lie outside the height field's extent."""
    (x0, x1), (y0, y1) = terrain.x_range, terrain.y_range
    return not (x0 <= xy[0] <= x1 and y0 <= xy[1] <= y1)


def run_episodes(env: SkateBatchEnv, controller, record_skates: bool = False,
                 on_episode=None) -> tuple[list[Episode], dict]:
    """Run until every env finished one episode. ``controller(env, obs, t)`` returns
    ('actions', a) or ('targets', q) for the batch; ``on_episode()`` is called as
    each env finishes its episode (progress)."""
    n = env.num_envs
    obs = env.reset()
    done_once = np.zeros(n, dtype=bool)
    episodes: list[Episode | None] = [None] * n
    start_x = env.state.base_pos[:, 0].copy()
    goal = getattr(env.task, "distance", None)  # tasks with a goal: track each episode's closest approach
    closest = np.full(n, np.inf)
    trace = {"t": [], "skates": []}
    edged = not env.terrain.is_flat
    t = 0
    while not done_once.all():
        shift = env.sim.shift.copy() if edged else None  # a finished env's shift is already its next episode's
        kind, value = controller(env, obs, t)
        obs, _, _, _, info = env.step(value) if kind == "actions" else env.step_targets(value)
        t += 1
        ep = info.get("episodes")
        if goal is not None:  # a finished env's state is already its next episode's: use its end position
            d = goal(env.state.base_pos)
            if ep is not None:
                d[ep["ids"]] = goal(ep["end_pos"])
            closest = np.where(done_once, closest, np.minimum(closest, d))
        if record_skates and not done_once[0]:
            trace["t"].append(t * env.control_dt)
            trace["skates"].append(env.actions.offsets[0].copy() if hasattr(env.actions, "offsets") else None)
        if ep is None:
            continue
        why = divergence_reasons(env, ep) if ep["diverged"].any() else {}
        for k, i in enumerate(ep["ids"]):
            if done_once[i]:
                continue
            done_once[i] = True
            length = int(ep["length"][k])
            end = ep["end_pos"][k]
            diverged = bool(ep["diverged"][k])
            episodes[i] = Episode(float(ep["return"][k]), length, [float(v) for v in end],
                                  bool(ep["success"][k]), bool(ep["fell"][k]) and not diverged,
                                  float((end[0] - start_x[i]) / (length * env.control_dt)),
                                  None if goal is None else float(closest[i]),
                                  bool(edged and off_height_field(env.terrain, end[:2] - shift[i])),
                                  diverged, why.get(int(i)))
            start_x[i] = 0.0
            if on_episode is not None:
                on_episode()
    return episodes, trace


def divergence_reasons(env: SkateBatchEnv, ep: dict) -> dict[int, str]:
    """Env id -> why the env core counted it diverged in the step just taken (the words of its
    warning), for the finished episodes ``ep`` of that step; called only on a step with one."""
    host = env.xp.host  # device tensors on Warp: reasons are read on the host, only on a step that diverged
    ids = host(ep["ids"])
    z = np.array(host(env.state.base_pos[:, 2]), dtype=float)
    z[ids] = host(ep["end_pos"])[:, 2]  # a diverged env is already reset: its height at the blow-up
    bad = ids[host(ep["diverged"]).astype(bool)]
    return {int(i): text.split(": ", 1)[-1] for i, text in zip(bad, env._divergence_reasons(bad, z))}


def reason_kinds(episodes: list[Episode]) -> dict[str, int]:
    """Diverged episodes per kind of reason (the reason's words before its first number:
    ``base speed``, ``joint speed``, ``the engine reset it``, ``a state not finite``)."""
    counts: dict[str, int] = {}
    for e in episodes:
        if e.diverged:
            for part in (e.divergence or "unknown").split(", "):
                kind = re.split(r" [-\d]", part, maxsplit=1)[0]
                counts[kind] = counts.get(kind, 0) + 1
    return dict(sorted(counts.items()))


def summarise(episodes: list[Episode], task: str) -> dict:
    """Means over episodes (return, length, fell rate; success rate for skate-to-goal, else None),
    the diverged episodes' count and reasons, and the mean forward speed over the episodes that
    did not diverge (a blown-up state's speed is no speed; None when every episode diverged).
    Returns and lengths keep the diverged episodes: the core scores the diverged step 0, so a
    return counts what the policy did until the blow-up."""
    kept = [e.forward_speed_mps for e in episodes if not e.diverged]
    out = {"episodes": len(episodes),
           "mean_return": float(np.mean([e.ret for e in episodes])),
           "mean_length": float(np.mean([e.length for e in episodes])),
           "mean_forward_speed_mps": float(np.mean(kept)) if kept else None,
           "fell_rate": float(np.mean([e.fell for e in episodes])),
           "diverged": sum(e.diverged for e in episodes),
           "divergence_reasons": reason_kinds(episodes)}
    # one key for every task (null where the task has no success), as train's summary
    out["success_rate"] = float(np.mean([e.success for e in episodes])) if task_type(task).has_success else None
    if task_type(task).has_success:
        out["successes"] = int(sum(e.success for e in episodes))
    out["per_episode"] = [e.to_dict() for e in episodes]
    return out


def policy_controller(policy, stochastic: bool, seed: int = 0):
    """Sampled actions come from a torch random stream of the controller's own,
    seeded by ``seed``: an evaluation gives the same episodes whatever ran before
    it in the process (training, other evaluations), and leaves torch's global
    stream as it found it."""
    if not stochastic:
        return lambda env, obs, t: ("actions", policy.act(obs, stochastic=False))
    import torch

    stream = [torch.Generator().manual_seed(int(seed)).get_state()]

    def control(env, obs, t):
        with torch.random.fork_rng(devices=[]):
            torch.set_rng_state(stream[0])
            a = policy.act(obs, stochastic=True)
            stream[0] = torch.get_rng_state()
        return "actions", a
    return control


def gait_controller(gait=None):
    """The open-loop gait through the env's IK (fs-cs) or slides (ss), ignoring observations."""
    gait = gait or OpenLoopGait()
    live_ik = {}

    def control(env, obs, t):
        off = np.broadcast_to(gait.offsets((t + 1) * env.control_dt), (env.num_envs, 4, 4))
        if env.system.skate_space and not env.system.needs_ik:  # ss: the offsets are the servo targets
            return "targets", off.reshape(env.num_envs, -1).copy()
        if "ik" not in live_ik:  # the gait leaves the action lattice: solve IK live
            live_ik["ik"] = make_ik(env.robot, "function")
        return "targets", live_ik["ik"].solve(env.nominal_skates[None] + off)
    return control


def evaluation_configs(cfg: EnvConfig, episodes: int, terrains_dir=None, batch: int = 16,
                       terrain_offset: int = 0, terrain_overrides: dict | None = None):
    """(EnvConfig, Terrain or None) per batch of episodes. ``terrains_dir`` is a terrain
    set (its directory or index.json, or a list of Terrain); terrain k of it gets seed
    ``seed + terrain_offset + k`` (a slice of a set keeps its terrains' seeds), and
    ``terrain_overrides`` are applied after each terrain's own friction and amplitude."""
    if terrains_dir is None:
        out, left, k = [], episodes, 0
        while left > 0:
            n = min(batch, left)
            out.append((cfg.replace(num_envs=n, seed=cfg.seed + 1000 * k), None))
            left -= n
            k += 1
        return out
    if isinstance(terrains_dir, (list, tuple)):
        terrains, where = list(terrains_dir), "the given terrains"
    else:
        index = Path(terrains_dir)
        if index.is_dir():
            index = index / "index.json"
        terrains, where = load_terrain_set(index), f"'{index}'"
    if episodes > len(terrains):  # say so: a 3-terrain set must not silently give 3 episodes
        print(f"note: {episodes} episodes on a set of {len(terrains)} terrains ({where}): episode k runs on "
              f"terrain k mod {len(terrains)}", file=sys.stderr)
    out = []
    for k in range(episodes):
        ter = terrains[k % len(terrains)]
        c = cfg.replace(num_envs=1, seed=cfg.seed + terrain_offset + k, friction_range=(ter.friction, ter.friction),
                        terrain_amplitude=max(ter.amplitude, 1e-6), terrain_amplitude_range=None)
        out.append((c.replace(**terrain_overrides) if terrain_overrides else c, ter))
    return out


def evaluate(checkpoint, backend: str = "mujoco", episodes: int = 10, terrains=None,
             stochastic: bool = False, seed: int = 0, overrides: dict | None = None,
             on_episode=None, terrain_offset: int = 0, terrain_overrides: dict | None = None,
             torch_threads: int | None = 1) -> dict:
    """A checkpoint's episodes summarised (see :func:`evaluation_configs` for terrains);
    ``on_episode()`` is called as each one ends. The policy runs on ``torch_threads``
    threads (None: as they are), one by default for the reason ``TrainConfig.torch_threads`` gives."""
    # torch-backed modules here, not at the top: the gait's evaluation needs no torch, and
    # importing this module (sweep's workers, reproduce's gait rows) stays free of it
    from skatesim.envs.vec_env import SkateVecEnv
    from skatesim.train.ppo.policy import load_policy
    from skatesim.train.runs.checkpoints import check_compatible, checkpoint_meta, checkpoint_path, load_checkpoint
    from skatesim.train.ppo.runner import torch_threads as threads_of_torch

    path = checkpoint_path(checkpoint)
    policy = None
    all_eps: list[Episode] = []
    with threads_of_torch(torch_threads):
        for cfg_k, ter in _configs_for(path, backend, episodes, terrains, seed, overrides or {}, terrain_offset,
                                       terrain_overrides):
            vec = SkateVecEnv(cfg_k, terrain=ter, arrays="numpy")  # run_episodes reads host arrays
            if policy is None:  # another system (overrides) must take the policy's observation and action
                check_compatible(checkpoint_meta(load_checkpoint(path)), vec.num_obs, vec.num_actions,
                                 what=f"system {cfg_k.system}")
            policy, _ = load_policy(path, env=vec) if policy is None else (policy, None)
            eps, _ = run_episodes(vec.core, policy_controller(policy, stochastic, seed=cfg_k.seed),
                                  on_episode=on_episode)
            all_eps += eps
            vec.close()
    out = {"checkpoint": str(path), "backend": backend, "system": policy.config.env.system,
           "task": policy.config.env.task, "deterministic": not stochastic, "seed": seed}
    out.update(ran_on(policy.config.env.system, cfg_k))  # cfg_k: the last batch's, every batch's system
    out.update(summarise(all_eps, policy.config.env.task))
    return out


def ran_on(trained_on: str | None, cfg: EnvConfig) -> dict:
    """Which system a controller trained on (None: the gait, trained on none) and which it
    ran on, with the IK mode and reference slew where that system reaches its joints through
    IK (else None)."""
    ik = cfg.system_spec.needs_ik
    return {"trained_on": trained_on, "evaluated_on": cfg.system, "ik_mode": cfg.ik_mode if ik else None,
            "reference_slew": cfg.reference_slew if ik else None}


def evaluation_env(cfg: EnvConfig, backend: str, seed: int, **overrides) -> EnvConfig:
    """A policy's training env as evaluation runs it: on ``backend`` with ``seed``, nominal
    dynamics, the whole amplitude range at once, progress-only returns and the task's success circle."""
    return cfg.replace(backend=backend, seed=seed, **{**TRAINING_ONLY, **overrides})


def _configs_for(path, backend, episodes, terrains, seed, overrides, terrain_offset=0, terrain_overrides=None):
    from skatesim.train.runs.checkpoints import checkpoint_meta, load_checkpoint  # torch: see evaluate()

    cfg = evaluation_env(TrainConfig.from_dict(checkpoint_meta(load_checkpoint(path)).config).env,
                         backend, seed, **overrides)
    return evaluation_configs(cfg, episodes, terrains, terrain_offset=terrain_offset,
                              terrain_overrides=terrain_overrides)


def evaluate_gait(cfg: EnvConfig, episodes: int = 10, terrains=None, gait=None, on_episode=None) -> dict:
    """Summary of the open-loop gait over ``episodes`` episodes (on the ``terrains`` folder if given);
    ``on_episode()`` is called as each one ends."""
    eps_all: list[Episode] = []
    for cfg_k, ter in evaluation_configs(cfg, episodes, terrains):
        env = SkateBatchEnv(cfg_k, terrain=ter)
        eps, _ = run_episodes(env, gait_controller(gait), on_episode=on_episode)
        eps_all += eps
        env.close()
    out = {"controller": "open-loop gait", "backend": cfg.backend, "system": cfg.system, "task": cfg.task}
    out.update(ran_on(None, cfg.replace(ik_mode="function")))  # gait_controller solves its IK live
    out.update(summarise(eps_all, cfg.task))
    return out
