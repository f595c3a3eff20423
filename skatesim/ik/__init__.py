"""Inverse kinematics for the skates: task-space references -> joint targets.

The policy acts on each skate's (x, y, z, phi) in the body frame (the paper's
Cartesian action space); the full robot needs 7 joint targets per limb. Each
skate has 6 constraints: the site position (3) and its orientation Rz(phi),
i.e. yaw phi with the skate's z axis vertical (axle horizontal, wheel upright).
A limb has 7 joints, so one redundant degree of freedom is left; it is spent
on staying close to the nominal skating pose.

Precisely, a solution is the local minimiser of |q - q_nominal|^2 subject to the
6 constraints f(q) = target. Because that is a well-defined point (not the end
of some iteration path), every mode below returns the same joint targets for
the same reference to solver tolerance, wherever it was warm-started from, and
neighbouring references give neighbouring solutions of one family. For this
robot the joint ranges are centred on the nominal pose, so the posture bias is
also the limit avoidance; joints are clipped to their ranges as well.

It is found by damped Newton on the optimality conditions, a square system of 7
equations: f(q) = target and g(q) = n(q).(q - q_nominal) = 0, n(q) the limb's
self-motion direction (null vector of the 6 x 7 Jacobian J). Each iteration

    dq = J# e + alpha n,   J# = J^T (J J^T + lambda^2 I)^-1,  lambda^2 = 0.1 |e|^2,
    alpha chosen so that grad g . dq = -g,

with grad g = n - D^T u, D = d/ds J(q + s n) (the constraints' curvature along
the self-motion, in closed form for a revolute chain) and u the posture term's
multipliers. Dropping D gives the textbook null-space posture step
(Gauss-Newton), which converged only linearly here (rate up to 0.3 at the
box edges: 18 iterations per control step to 1e-10 on a skating gait); with D
it is quadratic (4 iterations, 2 with the function mode's predictor). The Levenberg-Marquardt damping vanishes with the error,
so it guards steps far from the target but never biases the converged answer.
Steps are clamped to ``max_step`` rad.

Three modes share one interface, ``solve(refs (N, 4, 4)) -> (N, n_actuated)``
in ``robot.actuated_joint_names`` order, and ``reset(env_ids)``:

- ``function``: solve every call, warm-started from each environment's last
  solution;
- ``table``: precomputed over the action lattice (nominal + integer multiples
  of eps inside a :class:`SkateBox`), swept outward from the nominal pose with
  warm starts from neighbours and cached on disk;
- ``cache``: the same lattice keys, filled on demand by the function solver.

Every mode, the solver and the chain kinematics run in the array namespace of their
input (``skatesim/arrays.py``): numpy arrays, or torch tensors that stay on their
device (the env core there), with one implementation for both.

Only the robot description is used (never a simulator). One module per job:

- ``chain``: kinematics of the root -> skate-site chains (:class:`SkateKinematics`,
  a specialisation of :class:`skatesim.kinematics.ForwardKinematics` built from
  the same bodies; the env's skate observations use it too), ``task_error``;
- ``solver``: :class:`SkateIK`, the batched damped Newton solver above;
- ``lattice``: :class:`SkateBox`, lattice coordinates, :func:`build_table`;
- ``modes``: the mode interface :class:`SkateIKMode` (a concrete ``solve``, a
  no-op ``reset``), the three modes, the table's disk cache, :func:`make_ik`.
"""
from skatesim.ik.chain import (ChainConsts, SkateKinematics, chain_kinematics, nominal_skate_states,
                               skate_states_from_joints, task_error)
from skatesim.ik.lattice import DIM_NAMES, SkateBox, build_table, check_refs, flat_index, lattice_index
from skatesim.ik.modes import (MODES, STALE_CHECK_POINTS, TABLE_FORMAT, CacheIK, FunctionIK, SkateIKMode,
                               TableIK, WarmStarts, default_cache_dir, make_ik)
from skatesim.ik.solver import IKResult, SkateIK

__all__ = ["SkateKinematics", "ChainConsts", "chain_kinematics", "task_error", "SkateIK", "IKResult",
           "SkateBox", "DIM_NAMES", "check_refs", "lattice_index", "flat_index", "build_table",
           "SkateIKMode", "WarmStarts", "FunctionIK", "TableIK", "CacheIK", "make_ik", "default_cache_dir",
           "nominal_skate_states", "skate_states_from_joints", "MODES", "TABLE_FORMAT", "STALE_CHECK_POINTS"]
