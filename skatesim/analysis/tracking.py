"""Replay one sequence of skate references on two systems and say how each tracks it.

``replay`` drives one system (a robot, and for hinge-limbed robots an IK mode) in any
engine from the nominal standing pose at rest, holding each control step's references as
the env would (ss: the slide/yaw targets; fs-cs: the IK's joint targets), and records per
control step the achieved skate offsets (forward kinematics of the description, in the body
frame), their rates, the task-space servo force, the body's motion, the wheels' ground loads
and slip. ``tracking_report`` turns a trace into per-skate, per-axis figures: RMS error, lag
(the delay that best aligns the achieved offset with the reference, by cross-correlation),
peak speed and force. ``compare`` does both systems and the RMS gap between their skates.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skatesim import validation as v
from skatesim.analysis.probes import WheelKinematics, wheel_loads
from skatesim.analysis.references import AXES, SKATE_NAMES, References
from skatesim.backends.engines import BACKENDS, make_backend
from skatesim.backends.servo import pd_torque
from skatesim.description import Robot, Scene, Terrain
from skatesim.ik import make_ik, nominal_skate_states
from skatesim.ik.chain import SkateKinematics
from skatesim.kinematics import ForwardKinematics
from skatesim.robots import ROBOTS, load_robot
from skatesim.systems import IK_MODES
from skatesim.tasks import fallen

_ROWS = [0, 1, 2, 5]  # (x, y, z, phi) rows of a (v, omega) Jacobian
# the presets by the paper's system names; any robot of robots.ROBOTS works through TrackedSystem
PRESETS = {"ss": ("simple", None), "fs-cs": ("robosimian", "function"), "fs-cs-table": ("robosimian", "table")}


@dataclass(frozen=True)
class TrackedSystem:
    """A robot that takes skate references: one with slide/yaw skates (``ik_mode`` None) or
    one with hinge limbs, through IK mode ``ik_mode`` ('function', 'table', 'cache')."""
    robot: str | Robot  # a name of robots.ROBOTS, or a description (a variant under study)
    ik_mode: str | None = None
    label: str = ""

    def __post_init__(self):
        if not isinstance(self.robot, Robot):
            v.choice("TrackedSystem", "robot", self.robot, ROBOTS)
        if self.ik_mode is not None:
            v.choice("TrackedSystem", "ik_mode", self.ik_mode, IK_MODES)
        if not self.label:
            name = self.robot.name if isinstance(self.robot, Robot) else self.robot
            object.__setattr__(self, "label", name + (f"+{self.ik_mode}-ik" if self.ik_mode else ""))

    @classmethod
    def named(cls, name: str) -> "TrackedSystem":
        """A preset by name ('ss', 'fs-cs', 'fs-cs-table'), or 'ROBOT' / 'ROBOT:IK_MODE'."""
        if name in PRESETS:
            robot, ik = PRESETS[name]
            return cls(robot, ik, name)
        robot, _, ik = name.partition(":")
        return cls(robot, ik or None, name)


@dataclass
class Trace:
    """One replay, one row per control step (skate order fr, rr, rl, fl; axes x, y, z, phi)."""
    system: str
    backend: str
    references: str
    t: np.ndarray  # (T,) s
    reference: np.ndarray  # (T, 4, 4) offsets asked for
    achieved: np.ndarray  # (T, 4, 4) offsets reached (body frame)
    rates: np.ndarray  # (T, 4, 4) their time derivatives
    force: np.ndarray  # (T, 4, 4) servo force (N) / yaw torque (N m) at the skate, gravity share included
    base_pos: np.ndarray  # (T, 3) world
    base_vel: np.ndarray  # (T, 3) world
    wheel_load: np.ndarray  # (T, 4) N, NaN if the engine has no probe
    slip: np.ndarray  # (T, 4, 2) longitudinal, lateral m/s
    fell_at: int | None = None  # first control step that fell, if any


def _servo_force(robot, kin: SkateKinematics | None, sim, state) -> np.ndarray:
    """(4, 4) task-space servo force: the PD torques at the sample mapped through the
    skate Jacobian (F = (J^T)^+ tau), or the slide/yaw efforts themselves."""
    act = sim.actuated_index
    tau = pd_torque(sim.references, state.joint_pos[:, act], state.joint_vel[:, act], sim.kp * sim.gain_scale[:, None],
                    sim.kd, sim.tau_max)[0]
    if kin is None:
        return tau.reshape(4, 4)
    _, _, J = kin.jacobian(kin.limb_q(state.joint_pos[:, act])[0])
    tau_l = kin.limb_q(tau)
    return np.stack([(np.linalg.pinv(J[s].T) @ tau_l[s])[_ROWS] for s in range(kin.n_skates)])


def replay(system: TrackedSystem | str, refs: References, backend: str = "mujoco",
           terrain: Terrain | None = None, dt: float = 0.002, probe_loads: bool = True) -> Trace:
    """Hold ``refs`` on ``system`` in ``backend`` from the nominal pose at rest (one env);
    the physics step is ``dt`` and the control step ``refs.control_dt``."""
    system = TrackedSystem.named(system) if isinstance(system, str) else system
    v.choice("replay", "backend", backend, BACKENDS)
    decimation = int(round(refs.control_dt / dt))
    if decimation < 1 or abs(decimation * dt - refs.control_dt) > 1e-9:
        v.fail("replay", "control_dt", refs.control_dt, f"must be a whole multiple of dt = {dt}")
    robot = system.robot if isinstance(system.robot, Robot) else load_robot(system.robot)
    hinge = _hinge_kinematics(robot)
    if (hinge is None) != (system.ik_mode is None):
        v.fail("replay", "ik_mode", system.ik_mode, f"does not fit robot '{system.robot}' "
               f"({'hinge limbs need an IK mode' if hinge is not None else 'slide skates take no IK'})")
    ik = make_ik(robot, system.ik_mode) if hinge is not None else None
    nominal = nominal_skate_states(robot) if hinge is not None else ForwardKinematics(robot).skate_states(
        robot.default_joint_vector())
    fk, wheels = ForwardKinematics(robot), WheelKinematics(robot)
    scene = Scene(robot, terrain=terrain or Terrain(), dt=dt, decimation=decimation)
    T = refs.steps
    rec = {k: np.zeros(s) for k, s in (("achieved", (T, 4, 4)), ("rates", (T, 4, 4)), ("force", (T, 4, 4)),
                                       ("base_pos", (T, 3)), ("base_vel", (T, 3)), ("wheel_load", (T, 4)),
                                       ("slip", (T, 4, 2)))}
    fell_at = None
    with make_backend(backend, scene, 1) as sim:
        for k in range(T):
            off = refs.offsets[k][None]
            target = off.reshape(1, -1) if ik is None else ik.solve(nominal[None] + off)
            s = sim.step(target)
            h = 1e-5
            both = fk.skate_states(np.stack([s.joint_pos - h * s.joint_vel, s.joint_pos + h * s.joint_vel]))[:, 0]
            rec["achieved"][k] = 0.5 * (both[0] + both[1]) - nominal
            rec["rates"][k] = (both[1] - both[0]) / (2 * h)
            rec["force"][k] = _servo_force(robot, hinge, sim, s)
            rec["base_pos"][k], rec["base_vel"][k] = s.base_pos[0], s.base_lin_vel[0]
            rec["wheel_load"][k] = wheel_loads(sim) if probe_loads else np.nan
            rec["slip"][k] = wheels.slip(s)[0]
            if fell_at is None and bool(fallen(s.torso_contact, s.base_quat)[0]):
                fell_at = k
            if not np.all(np.isfinite(s.base_pos)):
                fell_at = k if fell_at is None else fell_at
                rec = {n: np.where(np.arange(T).reshape((T,) + (1,) * (a.ndim - 1)) >= k, np.nan, a)
                       for n, a in rec.items()}
                break
    return Trace(system.label, backend, refs.name, refs.times, refs.offsets.copy(), fell_at=fell_at, **rec)


def _hinge_kinematics(robot) -> SkateKinematics | None:
    try:
        return SkateKinematics(robot)
    except ValueError:  # slide skates (the simple system)
        return None


@dataclass(frozen=True)
class AxisTracking:
    """How one skate followed one axis (m or rad; s; m/s or rad/s; N or N m)."""
    rms_error: float
    lag_s: float  # NaN where the reference does not move on this axis
    reference_peak_speed: float
    peak_speed: float
    rms_force: float
    peak_force: float


@dataclass(frozen=True)
class SkateTracking:
    """One skate: its four axes, its wheel's mean ground load and RMS slip."""
    skate: str
    axes: dict[str, AxisTracking]
    mean_wheel_load: float
    rms_slip_longitudinal: float
    rms_slip_lateral: float


@dataclass(frozen=True)
class TrackingReport:
    """A trace's figures: per skate, and the body's motion."""
    system: str
    backend: str
    references: str
    seconds: float
    skates: tuple[SkateTracking, ...]
    mean_body_vx: float  # m/s, world x displacement over the replay's time
    mean_body_speed: float  # m/s, mean of the horizontal speed
    fell_at_s: float | None = None


def lag_seconds(reference: np.ndarray, achieved: np.ndarray, dt: float, max_lag_s: float = 1.0) -> float:
    """The delay (s, >= 0) that best aligns ``achieved`` with ``reference``: the peak of their
    normalised cross-correlation over lags 0 .. max_lag_s, refined by a parabola through the
    peak and its neighbours. NaN when the reference is constant."""
    r = reference - reference.mean()
    a = achieved - achieved.mean()
    if np.ptp(reference) < 1e-12:
        return float("nan")
    n = len(r)
    lags = np.arange(0, min(n - 2, int(round(max_lag_s / dt))) + 1)
    c = np.array([np.dot(r[:n - k], a[k:]) / (n - k) for k in lags])
    i = int(np.argmax(c))
    shift = 0.0
    if 0 < i < len(c) - 1:
        den = c[i - 1] - 2 * c[i] + c[i + 1]
        shift = 0.5 * (c[i - 1] - c[i + 1]) / den if den < 0 else 0.0
    return float((lags[i] + shift) * dt)


def tracking_report(trace: Trace) -> TrackingReport:
    """Per skate and axis: RMS error, lag, peak speeds and forces; wheel loads and slip; body speed."""
    dt = float(trace.t[1] - trace.t[0])
    n = len(trace.t) if trace.fell_at is None else max(trace.fell_at, 2)
    sl = slice(0, n)
    skates = []
    for s, name in enumerate(SKATE_NAMES):
        axes = {}
        for k, ax in enumerate(AXES):
            ref, got = trace.reference[sl, s, k], trace.achieved[sl, s, k]
            ref_rate = np.diff(ref) / dt
            axes[ax] = AxisTracking(
                rms_error=float(np.sqrt(np.mean((got - ref) ** 2))), lag_s=lag_seconds(ref, got, dt),
                reference_peak_speed=float(np.max(np.abs(ref_rate))) if len(ref_rate) else 0.0,
                peak_speed=float(np.max(np.abs(trace.rates[sl, s, k]))),
                rms_force=float(np.sqrt(np.mean(trace.force[sl, s, k] ** 2))),
                peak_force=float(np.max(np.abs(trace.force[sl, s, k]))))
        slip = trace.slip[sl, s]
        skates.append(SkateTracking(name, axes, float(np.mean(trace.wheel_load[sl, s])),
                                    float(np.sqrt(np.mean(slip[:, 0] ** 2))), float(np.sqrt(np.mean(slip[:, 1] ** 2)))))
    seconds = float(trace.t[n - 1])
    start_x = 0.0  # every replay starts at the origin
    return TrackingReport(
        trace.system, trace.backend, trace.references, seconds, tuple(skates),
        mean_body_vx=float((trace.base_pos[n - 1, 0] - start_x) / seconds),
        mean_body_speed=float(np.mean(np.linalg.norm(trace.base_vel[sl, :2], axis=1))),
        fell_at_s=None if trace.fell_at is None else float(trace.t[trace.fell_at]))


@dataclass
class Comparison:
    """Two systems on one reference sequence: each one's report, and per skate and axis the
    RMS gap between their achieved offsets (what a policy sees differently)."""
    references: str
    backend: str
    reports: tuple[TrackingReport, TrackingReport]
    gap_rms: np.ndarray  # (4, 4)
    traces: tuple[Trace, Trace] = field(repr=False, default=None)


def compare(refs: References, a: TrackedSystem | str = "ss", b: TrackedSystem | str = "fs-cs",
            backend: str = "mujoco", terrain: Terrain | None = None, dt: float = 0.002) -> Comparison:
    """Replay ``refs`` on systems ``a`` and ``b`` in ``backend`` from the same start."""
    ta = replay(a, refs, backend, terrain, dt)
    tb = replay(b, refs, backend, terrain, dt)
    n = min(x for x in (ta.fell_at, tb.fell_at, len(ta.t)) if x is not None)
    gap = np.sqrt(np.nanmean((ta.achieved[:max(n, 2)] - tb.achieved[:max(n, 2)]) ** 2, axis=0))
    return Comparison(refs.name, backend, (tracking_report(ta), tracking_report(tb)), gap, (ta, tb))


def format_table(comparison: Comparison, axes=("y", "phi")) -> str:
    """A markdown table: per system, skate and axis the RMS error, lag, peak speeds and force;
    then body speed, wheel loads and slip."""
    lines = [f"references '{comparison.references}' in {comparison.backend}", "",
             "| system | skate | axis | rms error | lag (s) | ref peak speed | peak speed | rms force | gap rms |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for rep in comparison.reports:
        for s, sk in enumerate(rep.skates):
            for ax in axes:
                a = sk.axes[ax]
                gap = comparison.gap_rms[s, AXES.index(ax)]
                lines.append(f"| {rep.system} | {sk.skate} | {ax} | {a.rms_error:.4f} | {a.lag_s:.3f} | "
                             f"{a.reference_peak_speed:.3f} | {a.peak_speed:.3f} | {a.rms_force:.1f} | {gap:.4f} |")
    lines += ["", "| system | body vx (m/s) | body speed (m/s) | wheel loads (N) | rms slip long / lat (m/s) | fell at (s) |",
              "| --- | --- | --- | --- | --- | --- |"]
    for rep in comparison.reports:
        loads = " / ".join(f"{s.mean_wheel_load:.0f}" for s in rep.skates)
        slip = " / ".join(f"{s.rms_slip_longitudinal:.3f},{s.rms_slip_lateral:.3f}" for s in rep.skates)
        lines.append(f"| {rep.system} | {rep.mean_body_vx:.3f} | {rep.mean_body_speed:.3f} | {loads} | {slip} | "
                     f"{'-' if rep.fell_at_s is None else f'{rep.fell_at_s:.2f}'} |")
    return "\n".join(lines)
