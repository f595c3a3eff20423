"""Skate IK against the description's own forward kinematics (and MuJoCo's),
over whole action lattices rather than hand-picked points."""
from __future__ import annotations

import itertools

import mujoco
import numpy as np
import pytest

from skatesim.backends.mujoco_compile import compile_scene
from skatesim.description import Scene
from skatesim.ik import (CacheIK, FunctionIK, SkateBox, SkateIK, SkateKinematics, TableIK,
                         default_cache_dir, make_ik, nominal_skate_states,
                         skate_states_from_joints)
from skatesim.kinematics import ForwardKinematics
from skatesim.robots.robosimian import nominal_qpos, robosimian
from skatesim.robots.robosimian import nominal_skate_states as robot_nominal_skates

POS_TOL, YAW_TOL, AXLE_TOL = 1e-3, 5e-3, 1e-2  # the acceptance figures
STEP_TOL = 0.05  # rad per joint between lattice neighbours
WIDE_EPS = (0.02, 0.02, 0.02, 0.05)  # coarser lattice for the 4-D wide box


@pytest.fixture(scope="module")
def robot():
    return robosimian()


@pytest.fixture(scope="module")
def fk(robot):
    return ForwardKinematics(robot)


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("ik_tables")


@pytest.fixture(scope="module")
def table(robot, cache_dir):
    return make_ik(robot, "table", cache_dir=cache_dir)


@pytest.fixture(scope="module")
def wide_table(robot, cache_dir):
    return make_ik(robot, "table", box=SkateBox.wide(WIDE_EPS), cache_dir=cache_dir)


def full_q(robot, q_actuated: np.ndarray) -> np.ndarray:
    """Actuated joints -> the description's whole joint vector (wheels at 0)."""
    idx = [robot.joint_names.index(n) for n in robot.actuated_joint_names]
    q = np.zeros(q_actuated.shape[:-1] + (len(robot.joint_names),))
    q[..., idx] = q_actuated
    return q


def lattice_refs(ik) -> tuple[np.ndarray, np.ndarray]:
    """Every lattice reference (M, S, 4) and the table's answers (M, S*J)."""
    box, kin = ik.box, ik.kin
    offsets = box.offsets().reshape(-1, 4)
    refs = offsets[:, None, :] + kin.nominal_states[None]
    q = np.moveaxis(ik.table.reshape(kin.n_skates, -1, kin.n_joints), 0, 1)  # (M, S, J)
    return refs, kin.actuated(q)


def check_reaches(robot, fk, refs, q_act):
    """Position, yaw and upright wheel measured with the description's FK."""
    q = full_q(robot, q_act)
    bodies = fk.bodies(q)
    states = fk.skate_states(q)
    pos_err = np.abs(states[..., :3] - refs[..., :3]).max()
    yaw_err = np.abs(np.angle(np.exp(1j * (states[..., 3] - refs[..., 3])))).max()
    tilt = max(np.abs(np.arcsin(np.clip(fk.site(q, s, bodies)[0][..., 2, 1], -1, 1))).max()
               for s in robot.skate_sites)  # the axle (site y) against the horizontal
    assert pos_err < POS_TOL and yaw_err < YAW_TOL and tilt < AXLE_TOL, (pos_err, yaw_err, tilt)
    # and much better than the acceptance figures: solved to convergence
    assert pos_err < 1e-8 and yaw_err < 1e-8 and tilt < 1e-8, (pos_err, yaw_err, tilt)
    ranges = {j.name: j.range for j in robot.joints}
    lo = np.array([ranges[n][0] for n in robot.actuated_joint_names])
    hi = np.array([ranges[n][1] for n in robot.actuated_joint_names])
    assert np.all(q_act >= lo) and np.all(q_act <= hi)


# -- kinematics -----------------------------------------------------------------

def test_specialised_chain_fk_equals_description_fk(robot, fk):
    kin = SkateKinematics(robot)
    rng = np.random.default_rng(0)
    q = np.stack([rng.uniform(*(j.range or (-np.pi, np.pi)), 200) for j in robot.joints], -1)
    q_act = q[:, [robot.joint_names.index(n) for n in robot.actuated_joint_names]]
    R, p = kin.forward(kin.limb_q(q_act))
    bodies = fk.bodies(q)
    for s, name in enumerate(robot.skate_sites):
        R_ref, p_ref = fk.site(q, name, bodies)
        assert np.abs(R[:, s] - R_ref).max() < 1e-12
        assert np.abs(p[:, s] - p_ref).max() < 1e-12
    assert np.abs(skate_states_from_joints(robot, q_act) - fk.skate_states(q)).max() < 1e-12


def test_analytic_jacobian_matches_finite_differences(robot):
    kin = SkateKinematics(robot)
    rng = np.random.default_rng(1)
    q = kin.nominal_q + rng.uniform(-0.5, 0.5, (20, 4, 7))
    R, p, J = kin.jacobian(q)
    h = 1e-6
    for k in range(7):
        dq = np.zeros(7)
        dq[k] = h
        R2, p2 = kin.forward(q + dq)
        W = R2 @ np.swapaxes(R, -1, -2)  # I + [omega h]
        num = np.concatenate([(p2 - p) / h, np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], -1) / h], -1)
        assert np.abs(num - J[..., :, k]).max() < 1e-5


def test_description_fk_matches_mujoco_site_poses(robot, fk):
    compiled = compile_scene(Scene(robot))
    data = mujoco.MjData(compiled.model)
    rng = np.random.default_rng(2)
    sites = [s.name for b in robot.bodies for s in b.sites]
    worst_p = worst_R = 0.0
    for _ in range(100):
        q = np.array([rng.uniform(*(j.range or (-np.pi, np.pi))) for j in robot.joints])
        data.qpos[:] = 0.0
        data.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
        data.qpos[compiled.qpos_index] = q
        mujoco.mj_forward(compiled.model, data)
        bodies = fk.bodies(q)
        for name in sites:
            R, p = fk.site(q, name, bodies)
            worst_p = max(worst_p, np.abs(data.site(name).xpos - p).max())
            worst_R = max(worst_R, np.abs(data.site(name).xmat.reshape(3, 3) - R).max())
    assert worst_p < 1e-6 and worst_R < 1e-6, (worst_p, worst_R)


def test_nominal_skate_states_and_pose(robot):
    nom = nominal_skate_states(robot)
    assert np.abs(nom - robot_nominal_skates()).max() < 1e-12
    # wheel centres at (+-0.463, +-0.743, -0.711), skates yawed 0 (reference figures)
    assert np.allclose(np.abs(nom[:, :2]), (0.463, 0.743), atol=5e-3)
    assert np.allclose(nom[:, 2], -0.711, atol=5e-3) and np.abs(nom[:, 3]).max() < 1e-4
    # IK of the nominal skate states is the nominal pose (to 1e-7: the site
    # frames of the description are upright at the nominal pose only to ~2e-8 rad)
    q = make_ik(robot, "function").solve(nom[None])
    expect = np.array([nominal_qpos()[n] for n in robot.actuated_joint_names])
    assert np.abs(q[0] - expect).max() < 1e-7


# -- the whole lattice ------------------------------------------------------------

@pytest.mark.parametrize("which", ["table", pytest.param("wide_table", marks=pytest.mark.slow)])
def test_lattice_targets_reached_upright_and_in_range(which, robot, fk, request):
    ik = request.getfixturevalue(which)
    refs, q = lattice_refs(ik)
    offsets = refs - ik.nominal[None]
    # the lattice spans the box: its corners and edges are targets too
    assert np.allclose(offsets.min(axis=(0, 1)), ik.box.lo, atol=1e-12)
    assert np.allclose(offsets.max(axis=(0, 1)), ik.box.hi, atol=1e-12)
    check_reaches(robot, fk, refs, q)


def test_default_lattice_neighbours_are_smooth(table):
    Q = table.table  # (S, nx, ny, nz, nphi, J)
    for axis in range(1, 5):
        if Q.shape[axis] > 1:
            step = np.abs(np.diff(Q, axis=axis)).max()
            assert step < STEP_TOL, (axis, step)
    # one elbow family: the three pitch joints keep the nominal pose's signs
    nominal = table.kin.nominal_q[:, None, None, None, None]
    assert np.all(np.sign(Q[..., 1::2][..., :3]) == np.sign(nominal[..., 1::2][..., :3]))


@pytest.mark.slow
def test_wide_lattice_is_one_family(wide_table):
    """Coarse steps (2 cm, 0.05 rad) stay small everywhere in the wide box: no
    flips. (At 1 cm steps the stretched corner of the wide box needs up to
    0.076 rad per step; the fine-lattice edge test bounds it.)"""
    Q = wide_table.table
    for axis in range(1, 5):
        assert np.abs(np.diff(Q, axis=axis)).max() < 0.25
    kin = wide_table.kin
    nominal = kin.nominal_q[:, None, None, None, None]
    # the elbows (j2, j4) keep their signs ...
    assert np.all(np.sign(Q[..., [1, 3]]) == np.sign(nominal[..., [1, 3]]))
    # ... the wrist pitch j6 passes through 0 in one corner of the box, but with
    # the chain well-conditioned there: a smooth pass of the redundant limb, not a flip
    flat = np.moveaxis(Q.reshape(4, -1, 7), 0, 1)  # (M, S, J)
    near = np.abs(flat[..., 5]) < 0.05
    _, _, J = kin.jacobian(flat)
    sigma_min = np.linalg.svd(J, compute_uv=False)[..., -1]
    assert sigma_min.min() > 0.05 and sigma_min[near].min() > 0.05


@pytest.mark.slow
def test_wide_box_edges_at_fine_steps(robot, fk):
    """All 32 edges of the 4-D wide box walked at eps 0.01 (one lattice step
    per call, warm-started): targets reached, and steps bounded."""
    box = SkateBox.wide()
    ik = FunctionIK(robot, box, tol=1e-10)
    kin = ik.kin
    lo, hi = np.array(box.lo), np.array(box.hi)
    lines = []
    for d in range(4):
        for corner in itertools.product(*[(lo[e], hi[e]) for e in range(4) if e != d]):
            start = list(corner)
            start.insert(d, lo[d])
            k = int(round((hi[d] - lo[d]) / box.eps[d]))
            off = np.repeat(np.array(start)[None], k + 1, 0)
            off[:, d] = lo[d] + np.arange(k + 1) * box.eps[d]
            lines.append((d, off))
    worst = 0.0
    for d in range(4):
        group = [off for dd, off in lines if dd == d]  # 8 edges along d, one env each
        offs = np.stack(group, 1)  # (steps, 8, 4)
        # reach the first corner, then walk the edge
        refs = offs[:, :, None, :] + kin.nominal_states[None, None]
        prev = None
        for r in refs:
            q = ik.solve(r)
            check_reaches(robot, fk, r, q)
            if prev is not None:
                worst = max(worst, np.abs(q - prev).max())
            prev = q
    assert worst < 0.1, worst


@pytest.mark.slow
def test_wide_box_worst_fine_step_is_beyond_any_ik(robot):
    """The acceptance bound (< 0.05 rad between 1 cm neighbours) cannot hold in
    the wide box's corner: at the worst pair of the fine wide lattice (found by
    benchmarks/ik_wide_steps.py: skate 2, x -0.1, z -0.1, phi -0.3, y 0.09 ->
    0.10) every pair of solutions on the two self-motion curves differs by more
    than 0.05 rad in some joint. Our IK's step there is within 1.4x that bound."""
    from skatesim.redundancy import smallest_step

    ik = FunctionIK(robot, SkateBox.wide(), tol=1e-12)
    kin = ik.kin
    offsets = [np.array([-0.1, y, -0.1, -0.3]) for y in np.linspace(0.0, 0.1, 11)]
    solutions = [ik.solve_limbs((kin.nominal_states + off)[None])[0] for off in offsets]  # walked out
    s = 2
    qa, qb = solutions[-2][s], solutions[-1][s]
    ours = np.abs(qb - qa).max()
    bound = smallest_step(robot, s, kin.nominal_states[s] + offsets[-2], qa,
                          kin.nominal_states[s] + offsets[-1], qb, step=1e-3)
    assert ours > STEP_TOL and bound > STEP_TOL, (ours, bound)
    assert ours < 1.4 * bound, (ours, bound)


def test_radial_resolution_reaches_its_target_and_starts_at_the_nominal_solution(robot):
    from skatesim.ik import task_error
    from skatesim.redundancy import radial_solution

    ik = FunctionIK(robot, SkateBox.wide(), tol=1e-12)
    kin = ik.kin
    q_nom = ik.solve_limbs(kin.nominal_states[None])[0]
    s, off = 1, np.array([0.08, -0.1, -0.05, 0.2])
    np.testing.assert_allclose(radial_solution(robot, s, np.zeros(4), q_nom[s]), q_nom[s], atol=1e-12)
    q = radial_solution(robot, s, off, q_nom[s])
    R, p, _ = kin.jacobian(q[None], kin.consts.take(np.array([s])))
    assert np.abs(task_error((kin.nominal_states[s] + off)[None], R, p)).max() < 1e-9
    ours = ik.solve_limbs((kin.nominal_states + off)[None])[0][s]
    assert np.abs(q - ours).max() > 1e-3  # a different point of the same self-motion
    with pytest.raises(ValueError, match="substeps"):
        radial_solution(robot, s, off, q_nom[s], substeps=0)


# -- the three modes agree -----------------------------------------------------------

def serpentine(box: SkateBox) -> np.ndarray:
    """(steps, n_y, 4) offsets: one env per y value, each walking all phi values
    one eps at a time (so every default-lattice point is visited once)."""
    ny, nphi = box.shape[1], box.shape[3]
    ys = (np.arange(ny) + box.k_lo[1]) * box.eps[1]
    phis = (np.arange(nphi) + box.k_lo[3]) * box.eps[3]
    off = np.zeros((nphi, ny, 4))
    off[..., 1] = ys[None]
    off[..., 3] = phis[:, None]
    return off


def test_function_agrees_with_table_on_the_lattice(robot, table):
    fun = make_ik(robot, "function", tol=1e-10)
    nom = fun.nominal
    path = serpentine(table.box)
    # mirror the walk in y and/or phi for some skates so the limbs move differently
    sign = np.array([[1, 1, 1, 1], [1, -1, 1, 1], [1, 1, 1, -1], [1, -1, 1, -1]])
    worst = 0.0
    for off in path:
        refs = nom[None] + off[:, None, :] * sign[None]
        worst = max(worst, np.abs(fun.solve(refs) - table.solve(refs)).max())
    assert worst < 1e-6, worst
    # a random walk of +-eps actions in every skate and dimension of the box
    rng = np.random.default_rng(3)
    n = 32
    k = np.zeros((n, 4, 4), dtype=int)
    eps, klo, khi = np.array(table.box.eps), table.box.k_lo, table.box.k_hi
    fun.reset()
    for _ in range(120):
        k = np.clip(k + rng.integers(-1, 2, k.shape), klo, khi)
        refs = nom[None] + k * eps
        worst = max(worst, np.abs(fun.solve(refs) - table.solve(refs)).max())
    assert worst < 1e-6, worst


@pytest.mark.slow
def test_cold_jumps_to_wide_corners_match_the_swept_table(robot, wide_table):
    """The solution is a point (the constrained minimiser), not the end of a
    path: one cold solve from the nominal pose lands where the sweep did."""
    box = wide_table.box
    corners = np.array(list(itertools.product(*zip(box.lo, box.hi))))  # (16, 4)
    refs = corners[:, None, :] + wide_table.nominal[None]
    fun = make_ik(robot, "function", box=box, tol=1e-10)
    assert np.abs(fun.solve(refs) - wide_table.solve(refs)).max() < 1e-6
    assert fun.last.converged.all()


def test_cache_fills_on_demand(robot, table):
    cache = make_ik(robot, "cache")
    assert isinstance(cache, CacheIK) and cache.lookups == 0
    path = serpentine(table.box)
    refs = [cache.nominal[None] + off[:, None, :] for off in path]
    for r in refs:
        assert np.abs(cache.solve(r) - table.solve(r)).max() < 1e-6
    assert cache.hits == 0 and cache.misses == len(refs) * 21 * 4 and cache.hit_rate == 0.0
    assert cache.filled == table.box.size * 4
    cache.reset_stats()
    for r in refs:
        assert np.abs(cache.solve(r) - table.solve(r)).max() < 1e-6
    assert cache.hit_rate == 1.0 and cache.misses == 0


# -- interface ------------------------------------------------------------------------

def test_output_order_is_actuated_joint_order(robot, table):
    nom = table.nominal
    refs = np.repeat(nom[None], 2, 0)
    refs[1, 2, 1] += 0.05  # move only the rear-left skate (third) in y
    q = table.solve(refs)
    assert q.shape == (2, len(robot.actuated_joint_names))
    changed = {robot.actuated_joint_names[i][:2] for i in np.flatnonzero(np.abs(q[1] - q[0]) > 1e-9)}
    assert changed == {"rl"}
    assert robot.skate_sites[2] == "rl_skate"


def test_bad_refs_give_clear_errors(robot, table):
    nom = table.nominal
    fun = make_ik(robot, "function")
    cache = make_ik(robot, "cache")
    off = nom[None].copy()
    off[0, 1, 1] += 0.005  # half a lattice step
    for ik in (table, cache):
        with pytest.raises(ValueError, match=r"rr_skate.*y = .*off the action lattice.*eps_y"):
            ik.solve(off)
        out = nom[None].copy()
        out[0, 3, 3] += 0.31
        with pytest.raises(ValueError, match=r"fl_skate.*phi = .*outside the box.*\[-0.3, 0.3\]"):
            ik.solve(out)
        fixed = nom[None].copy()
        fixed[0, 0, 0] += 0.01  # x is not an action of the straight task
        with pytest.raises(ValueError, match=r"fr_skate.*x = .*outside the box"):
            ik.solve(fixed)
    for ik in (table, cache, fun):
        with pytest.raises(ValueError, match=r"shape \(N, 4, 4\).*got \(4, 4\)"):
            ik.solve(nom)
        with pytest.raises(ValueError, match=r"got \(1, 4, 3\)"):
            ik.solve(nom[None, :, :3])
        bad = nom[None].copy()
        bad[0, 2, 3] = np.nan
        with pytest.raises(ValueError, match=r"rl_skate.*phi = nan is not finite"):
            ik.solve(bad)
    with pytest.raises(ValueError, match="unknown IK mode"):
        make_ik(robot, "lookup")


def test_skate_box(robot):
    box = SkateBox()
    assert box.shape == (1, 21, 1, 61) and box.size == 1281
    wide = SkateBox.wide()
    assert wide.lo == (-0.1, -0.1, -0.1, -0.3) and wide.hi == (0.1, 0.1, 0.1, 0.3)
    assert wide.shape == (21, 21, 21, 61)
    assert SkateBox.wide(WIDE_EPS).shape == (11, 11, 11, 13)
    assert make_ik(robot, "cache", eps=(0.01, 0.02, 0.01, 0.05)).box.shape == (1, 11, 1, 13)
    with pytest.raises(ValueError, match="must contain the nominal offset 0"):
        SkateBox(lo=(0, 0.05, 0, 0), hi=(0, 0.1, 0, 0))
    with pytest.raises(ValueError, match="eps_phi"):
        SkateBox(eps=(0.01, 0.01, 0.01, 0.0))


def test_table_is_cached_on_disk(robot, table, cache_dir, monkeypatch, tmp_path):
    again = TableIK(robot, cache_dir=cache_dir)
    assert again.loaded_from_disk and again.path == table.path
    assert np.array_equal(again.table, table.table)
    other = TableIK(robot, SkateBox(eps=(0.01, 0.02, 0.01, 0.05)), cache_dir=cache_dir)
    assert other.path != table.path and not other.loaded_from_disk
    # the same lattice points, solved on another lattice, are the same solutions
    refs = other.nominal[None] + np.array([0, 0.06, 0, -0.2])
    assert np.abs(other.solve(refs) - table.solve(refs)).max() < 1e-9
    monkeypatch.setenv("SKATESIM_CACHE", str(tmp_path))
    assert default_cache_dir() == tmp_path / "ik"
    broken = tmp_path / "ik" / table.path.name
    broken.parent.mkdir(parents=True)
    broken.write_bytes(b"not a table")
    rebuilt = TableIK(robot)
    assert rebuilt.path == broken and not rebuilt.loaded_from_disk
    assert np.array_equal(rebuilt.table, table.table)
    assert TableIK(robot).loaded_from_disk


def test_table_from_another_ik_is_rebuilt_not_served(robot, table, monkeypatch, tmp_path, caplog):
    # same key (description, box, settings) but solutions of another redundancy
    # resolution: what a code change without a TABLE_FORMAT bump would leave on disk
    monkeypatch.setenv("SKATESIM_CACHE", str(tmp_path))
    fresh = TableIK(robot)
    stale = np.array(fresh.table)
    kin = fresh.kin
    _, _, J = kin.jacobian(np.moveaxis(stale, 0, -2))  # chains want (..., skate, joint)
    null = np.moveaxis(np.linalg.svd(J)[2][..., -1, :], -2, 0)
    moved = stale + 0.05 * null  # along the self-motion: still near the targets, not our solutions
    np.savez(fresh.path, q=moved, key=np.array(fresh.key), box=np.array("{}"))
    with caplog.at_level("WARNING", logger="skatesim.ik"):
        again = TableIK(robot)
    assert not again.loaded_from_disk and "rebuilding" in caplog.text
    assert np.array_equal(again.table, table.table)
    assert TableIK(robot).loaded_from_disk  # the rebuilt table replaced the stale file


@pytest.mark.parametrize("corruption", ["truncated", "empty", "byte_flipped"])
def test_unreadable_table_file_is_rebuilt_with_a_warning(robot, table, corruption, tmp_path, caplog):
    """A cache file that cannot be read (a killed write on a full disk, a bad sector) is
    rebuilt, with a warning naming it, instead of failing every fs-cs run until deleted."""
    path = tmp_path / table.path.name
    data = table.path.read_bytes()
    if corruption == "truncated":
        data = data[:len(data) // 2]
    elif corruption == "empty":
        data = b""
    else:  # one byte in the middle of the stored solutions
        mid = len(data) // 2
        data = data[:mid] + bytes([data[mid] ^ 0x01]) + data[mid + 1:]
    path.write_bytes(data)
    with caplog.at_level("WARNING", logger="skatesim.ik"):
        rebuilt = TableIK(robot, cache_dir=tmp_path)
    assert not rebuilt.loaded_from_disk and str(path) in caplog.text and "rebuilding" in caplog.text
    assert np.array_equal(rebuilt.table, table.table)
    assert TableIK(robot, cache_dir=tmp_path).loaded_from_disk  # the rebuilt table replaced the bad file


def test_function_state_and_reset(robot):
    fun = FunctionIK(robot)
    nom = fun.nominal
    target = nom[None] + np.array([0, 0.08, 0, 0.25])
    q1 = fun.solve(np.repeat(target, 3, 0))
    fun.reset([1])
    assert np.allclose(fun.q[1], fun.kin.nominal_q) and np.allclose(fun.q[0], fun.kin.limb_q(q1[0]))
    q2 = fun.solve(np.repeat(target, 3, 0))
    assert np.abs(q2 - q1).max() < 1e-8
    q5 = fun.solve(np.repeat(target, 5, 0))  # a new env count restarts from nominal
    assert q5.shape == (5, 28) and np.abs(q5 - q1[:1]).max() < 1e-8


def test_unreachable_target_stays_in_range(robot):
    solver = SkateIK(robot, max_iters=30)
    kin = solver.kin
    far = kin.nominal_states + np.array([0.0, -0.6, -0.4, 0.0])  # out of reach
    res = solver.solve(far, kin.nominal_q)
    assert not res.converged.all() or res.error.max() > 1e-3
    assert np.all(res.q >= kin.lower) and np.all(res.q <= kin.upper)
    assert np.all(np.isfinite(res.q))
