"""Compile a skatesim Scene into a MuJoCo model through ``mujoco.MjSpec``.

No XML is kept by hand: everything comes from the description. The servo law
is MuJoCo's general actuator with an affine bias,
``force = kp * ctrl - kp * q - kd * qdot`` clipped to the torque limit, which is
exactly the explicit PD law of the description (``ctrl`` is the slewed
reference). The Euler integrator keeps that PD explicit, as PyBullet's is.
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from skatesim.arrays import array_namespace
from skatesim.backends.servo import BatchState
from skatesim.description import Geom, Scene
from skatesim.rotations import rotate

TERRAIN_GEOM = "terrain"
ROOT_JOINT = "root"
HFIELD_BASE_DEPTH = 1.0

_GEOM_TYPES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
}


@dataclass
class CompiledScene:
    """A compiled MjModel and the indices a batch needs to read and write it."""
    model: mujoco.MjModel
    qpos_index: np.ndarray  # description joint i -> qpos address
    qvel_index: np.ndarray  # description joint i -> dof address
    hfield_id: int  # -1 for flat ground
    terrain_geom_id: int
    terrain_pos0: np.ndarray  # unshifted terrain geom position
    hfield_elevation: float  # compiled elevation range (m)
    hfield_zmin: float  # lowest height of the grid (m)
    sensor_torso: int  # sensordata index
    sensor_nonskate: np.ndarray  # sensordata indices
    sensor_self: int
    # every compiled copy of the height field, hfield_id first (identical data; a backend
    # without a per-world hfield_size gives each copy its own elevation): empty when flat
    hfield_ids: tuple[int, ...] = ()


def _add_geom(parent, g: Geom, condim: int, collide: bool, group: int):
    geom = parent.add_geom()
    geom.name = g.name
    geom.type = _GEOM_TYPES[g.kind]
    size = list(g.size) + [0.0] * (3 - len(g.size))
    geom.size = size
    geom.pos = list(g.pos)
    geom.quat = list(g.quat)
    geom.friction = [g.friction, 0.0, 0.0]
    geom.condim = condim
    geom.rgba = list(g.rgba)
    geom.group = group
    if not collide:
        geom.contype = 0
        geom.conaffinity = 0
        geom.mass = 0.0
    return geom


def _terrain_normalised(terrain):
    h = np.asarray(terrain.heights, dtype=float)
    zmin, zmax = float(h.min()), float(h.max())
    elev = zmax - zmin
    norm = (h - zmin) / elev if elev > 0 else np.zeros_like(h)
    return norm, zmin, elev


def build_spec(scene: Scene, hfield_copies: int = 1) -> mujoco.MjSpec:
    """The scene as an MjSpec; ``hfield_copies`` > 1 adds identical height-field
    assets (``terrain_hfield_1``, ...) that no geom uses yet."""
    spec = _new_spec(scene)
    _add_look(spec)
    _add_terrain(spec, scene.terrain, scene.contact, hfield_copies)
    _add_bodies(spec, scene.robot, scene.contact)
    _add_actuators(spec, scene.robot)
    _add_sensors(spec, scene.robot)
    return spec


def _new_spec(scene: Scene) -> mujoco.MjSpec:
    """An empty spec with the scene's compiler and physics options."""
    robot, contact = scene.robot, scene.contact
    spec = mujoco.MjSpec()
    spec.modelname = f"skatesim_{robot.name}"
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.autolimits = True
    spec.compiler.degree = False  # ranges are in radians
    opt = spec.option
    opt.timestep = scene.dt
    opt.gravity = list(scene.gravity)
    opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC if contact.cone == "elliptic" else mujoco.mjtCone.mjCONE_PYRAMIDAL
    opt.impratio = contact.impratio
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 720
    return spec


def _add_look(spec: mujoco.MjSpec) -> None:
    """The light and the ground's checker material."""
    world = spec.worldbody
    light = world.add_light()
    light.pos = [0, 0, 6]
    light.dir = [0, 0, -1]
    light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    tex = spec.add_texture()
    tex.name = "grid"
    tex.type = mujoco.mjtTexture.mjTEXTURE_2D
    tex.builtin = mujoco.mjtBuiltin.mjBUILTIN_CHECKER
    tex.rgb1 = [0.75, 0.78, 0.8]
    tex.rgb2 = [0.55, 0.6, 0.65]
    tex.width = tex.height = 256
    mat = spec.add_material()
    mat.name = "ground"
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    mat.texrepeat = [14, 12]


def _add_terrain(spec: mujoco.MjSpec, terrain, contact, hfield_copies: int) -> None:
    """The terrain geom: a plane, or the height field (and its copies)."""
    world = spec.worldbody
    tg = world.add_geom()
    tg.name = TERRAIN_GEOM
    tg.material = "ground"
    tg.friction = [terrain.friction, 0.0, 0.0]
    tg.condim = contact.condim
    tg.priority = 1  # the terrain's friction is the one in force at every contact
    if terrain.is_flat:
        tg.type = mujoco.mjtGeom.mjGEOM_PLANE
        tg.size = [0.0, 0.0, 0.05]  # infinite plane
    else:
        nrow, ncol = terrain.heights.shape
        hf = spec.add_hfield()
        hf.name = "terrain_hfield"
        hf.nrow, hf.ncol = nrow, ncol
        norm, zmin, elev = _terrain_normalised(terrain)
        hf.userdata = norm.ravel().tolist()  # elevation data, rows from -y to +y
        rx = (terrain.x_range[1] - terrain.x_range[0]) / 2
        ry = (terrain.y_range[1] - terrain.y_range[0]) / 2
        hf.size = [rx, ry, max(elev, 1e-6), HFIELD_BASE_DEPTH]
        tg.type = mujoco.mjtGeom.mjGEOM_HFIELD
        tg.hfieldname = "terrain_hfield"
        tg.pos = [sum(terrain.x_range) / 2, sum(terrain.y_range) / 2, zmin]
        for k in range(1, hfield_copies):
            copy = spec.add_hfield()
            copy.name = f"terrain_hfield_{k}"
            copy.nrow, copy.ncol, copy.size = nrow, ncol, list(hf.size)
            copy.userdata = hf.userdata


def _add_bodies(spec: mujoco.MjSpec, robot, contact) -> None:
    """The robot's bodies with their inertials, joints, geoms and sites, in description order."""
    world = spec.worldbody
    bodies = {}
    for b in robot.bodies:
        parent = world if b.parent is None else bodies[b.parent]
        body = parent.add_body()
        body.name = b.name
        body.pos = list(b.pos)
        body.quat = list(b.quat)
        if b.inertial is not None:
            body.mass = b.inertial.mass
            body.ipos = list(b.inertial.com)
            body.fullinertia = list(b.inertial.inertia)
            body.explicitinertial = True
        else:
            body.mass = 0.0
            body.inertia = [0.0, 0.0, 0.0]
            body.explicitinertial = True
        if b.parent is None:
            fj = body.add_freejoint()
            fj.name = ROOT_JOINT
        for j in b.joints:
            jt = body.add_joint()
            jt.name = j.name
            jt.type = mujoco.mjtJoint.mjJNT_HINGE if j.kind == "hinge" else mujoco.mjtJoint.mjJNT_SLIDE
            jt.axis = list(j.axis)
            jt.damping = [j.damping, 0.0, 0.0]
            jt.armature = j.armature
            if j.range is not None:
                jt.range = list(j.range)
                jt.limited = mujoco.mjtLimited.mjLIMITED_TRUE
            else:
                jt.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        for g in b.geoms:
            _add_geom(body, g, contact.condim, True, 0)
        for g in b.visuals:
            _add_geom(body, g, contact.condim, False, 1)
        for s in b.sites:
            site = body.add_site()
            site.name = s.name
            site.pos = list(s.pos)
            site.quat = list(s.quat)
        bodies[b.name] = body


def _add_actuators(spec: mujoco.MjSpec, robot) -> None:
    """One general actuator per servo: the PD law as a fixed gain and an affine bias."""
    for a in robot.actuators:
        act = spec.add_actuator()
        act.name = a.joint
        act.target = a.joint
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        gain = np.zeros(10)
        gain[0] = a.kp
        act.gainprm = gain
        bias = np.zeros(10)
        bias[1], bias[2] = -a.kp, -a.kd
        act.biasprm = bias
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-a.torque_limit, a.torque_limit]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE

    for b1, b2 in robot.collision_excludes:
        ex = spec.add_exclude()
        ex.bodyname1, ex.bodyname2 = b1, b2


def _add_sensors(spec: mujoco.MjSpec, robot) -> None:
    """Contact sensors: torso-ground, each non-skate body-ground, and robot self contact."""
    root = robot.bodies[0].name

    def contact_sensor(name, objtype, objname, reftype, refname):
        s = spec.add_sensor()
        s.name = name
        s.type = mujoco.mjtSensor.mjSENS_CONTACT
        s.objtype, s.objname = objtype, objname
        s.reftype, s.refname = reftype, refname
        prm = np.zeros(len(s.intprm), dtype=np.int32)
        prm[:3] = (1, 1, 1)  # data="found", reduce="mindist", num=1
        s.intprm = prm

    contact_sensor("torso_ground", mujoco.mjtObj.mjOBJ_BODY, root, mujoco.mjtObj.mjOBJ_GEOM, TERRAIN_GEOM)
    nonskate = [b.name for b in robot.bodies if b.geoms and b.name not in robot.skate_bodies]
    for n in nonskate:
        contact_sensor(f"ground_{n}", mujoco.mjtObj.mjOBJ_BODY, n, mujoco.mjtObj.mjOBJ_GEOM, TERRAIN_GEOM)
    contact_sensor("self", mujoco.mjtObj.mjOBJ_XBODY, root, mujoco.mjtObj.mjOBJ_XBODY, root)


def compile_scene(scene: Scene, hfield_copies: int = 1) -> CompiledScene:
    """Compile the scene; ``hfield_copies`` height-field assets (see :func:`build_spec`)."""
    if not (isinstance(hfield_copies, (int, np.integer)) and hfield_copies >= 1):
        raise ValueError(f"hfield_copies must be a positive integer, got {hfield_copies!r}")
    spec = build_spec(scene, hfield_copies)
    model = spec.compile()
    robot = scene.robot
    qpos_index = np.array([model.jnt_qposadr[model.joint(n).id] for n in robot.joint_names], dtype=int)
    qvel_index = np.array([model.jnt_dofadr[model.joint(n).id] for n in robot.joint_names], dtype=int)
    tgid = model.geom(TERRAIN_GEOM).id
    hid, zmin, elev, hids = -1, 0.0, 0.0, ()
    if not scene.terrain.is_flat:
        # A geom compiled at its body's origin gets geom_sameframe, and MuJoCo then ignores
        # geom_pos: the per-environment shift would silently do nothing. (The flat plane is
        # infinite: a shift does not move it in either engine.)
        model.geom_sameframe[tgid] = mujoco.mjtSameFrame.mjSAMEFRAME_NONE
        hid = model.hfield("terrain_hfield").id
        hids = (hid,) + tuple(model.hfield(f"terrain_hfield_{k}").id for k in range(1, hfield_copies))
        norm, zmin, elev = _terrain_normalised(scene.terrain)
        nrow, ncol = norm.shape
        for h in hids:
            adr = model.hfield_adr[h]
            model.hfield_data[adr:adr + nrow * ncol] = norm.ravel()

    def sadr(name):
        return int(model.sensor_adr[model.sensor(name).id])

    nonskate = [b.name for b in robot.bodies if b.geoms and b.name not in robot.skate_bodies]
    return CompiledScene(
        model=model, qpos_index=qpos_index, qvel_index=qvel_index, hfield_id=hid,
        terrain_geom_id=tgid, terrain_pos0=model.geom_pos[tgid].copy(),
        hfield_elevation=elev, hfield_zmin=zmin,
        sensor_torso=sadr("torso_ground"),
        sensor_nonskate=np.array([sadr(f"ground_{n}") for n in nonskate], dtype=int),
        sensor_self=sadr("self"), hfield_ids=hids,
    )


def mass_table(robot, model: mujoco.MjModel, body_mass, body_inertia, body_iquat) -> dict:
    """Per body of ``robot``: (mass, inertia matrix about the COM in the body frame) from an
    engine's arrays of body masses, principal inertias and inertial-frame quaternions."""
    out = {}
    for b in robot.bodies:
        bid = model.body(b.name).id
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, np.asarray(body_iquat[bid], dtype=float))
        R = R.reshape(3, 3)
        out[b.name] = (float(body_mass[bid]), R @ np.diag(np.asarray(body_inertia[bid], dtype=float)) @ R.T)
    return out


def batch_state(c: CompiledScene, qpos: np.ndarray, qvel: np.ndarray, sensors: np.ndarray):
    """The BatchState of N MuJoCo states (rows of qpos, qvel) and their accumulated
    sensordata: numpy arrays, or torch tensors on their device (MJWarp's state seen
    through ``wp.to_torch``)."""
    xp = array_namespace(qpos)
    quat = qpos[:, 3:7]
    return BatchState(
        base_pos=xp.copy(qpos[:, :3]),
        base_quat=xp.copy(quat),
        base_lin_vel=xp.copy(qvel[:, :3]),
        base_ang_vel=rotate(quat, qvel[:, 3:6]),  # MuJoCo's free-joint angular velocity is body-frame
        joint_pos=qpos[:, xp.const(c.qpos_index)],
        joint_vel=qvel[:, xp.const(c.qvel_index)],
        torso_contact=sensors[:, c.sensor_torso] > 0,
        nonskate_contact=(sensors[:, xp.const(c.sensor_nonskate)] > 0).any(axis=1),
        self_contact=sensors[:, c.sensor_self] > 0,
    )


def terrain_elevation(compiled: CompiledScene, amplitude_scale) -> np.ndarray:
    """The height field's elevation (hfield_size[2], m) at amplitude scale(s) ``amplitude_scale``:
    the compiled elevation times the scale (kept above 0: MuJoCo needs a positive size)."""
    return np.maximum(compiled.hfield_elevation * np.asarray(amplitude_scale, dtype=float), 1e-9)


def terrain_positions(compiled: CompiledScene, shift, amplitude_scale) -> np.ndarray:
    """The terrain geom's position (N, 3) for shifts ``shift`` (N, 2) and amplitude scales
    (N,): shifted in x and y; a height field's lowest point moves with the scale. The one
    place MuJoCo C (each env's model copy) and MuJoCo Warp (each world's pose) shift and scale it."""
    shift = np.atleast_2d(np.asarray(shift, dtype=float))
    pos = np.tile(compiled.terrain_pos0, (len(shift), 1))
    pos[:, :2] += shift
    if compiled.hfield_id >= 0:
        pos[:, 2] = compiled.hfield_zmin * np.broadcast_to(np.asarray(amplitude_scale, dtype=float), len(shift))
    return pos


def place_terrain(model: mujoco.MjModel, compiled: CompiledScene, shift, amplitude_scale: float) -> None:
    """Shift (dx, dy) and scale the heights of ``compiled``'s terrain in ``model`` (a copy
    of ``compiled.model``) without recompiling: geom position and height-field elevation."""
    if compiled.hfield_id >= 0:
        model.hfield_size[compiled.hfield_id, 2] = terrain_elevation(compiled, amplitude_scale)
    model.geom_pos[compiled.terrain_geom_id] = terrain_positions(compiled, shift, amplitude_scale)[0]
