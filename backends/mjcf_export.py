"""Write a compiled skatesim scene as MJCF: ``MjSpec.to_xml`` of the very spec the
MuJoCo backend compiles, with the height field beside it as a binary file.

MuJoCo's XML writer prints numbers with six significant digits. So every
numeric attribute of a named body, joint, geom, site and actuator is rewritten
at full precision from the spec, each body's inertia as the description's
``fullinertia`` (the writer's principal axes were rounded too), and the height
field goes to a binary file (MuJoCo's custom format: int32 nrow, int32 ncol,
float32 data) holding the float32 values the backend's model holds. The written
scene then loads to the backend's model: masses, inertias, joint ranges and
actuator gains equal (tested).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from skatesim.atomic import write_all
from skatesim.backends.mujoco_compile import _terrain_normalised, build_spec
from skatesim.description import Scene

SCENE_FILE = "scene.xml"


def write_mjcf(scene: Scene, out_dir) -> Path:
    """Write ``out_dir/scene.xml`` (and the height field's ``.bin``); returns the XML path.
    Every file is made in memory first and all are written together (``skatesim.atomic.write_all``):
    a failed write (a full disk) leaves ``out_dir`` as it was and names the path."""
    out = Path(out_dir)
    spec = build_spec(scene)
    spec.compile()  # to_xml needs a compiled spec
    root = ET.fromstring(spec.to_xml())
    _full_precision(root, spec)  # before the hfield loop below reads nrow, ncol
    files: dict[Path, bytes] = {}
    for hf in root.iter("hfield"):
        nrow, ncol = int(hf.get("nrow")), int(hf.get("ncol"))
        norm, _, _ = _terrain_normalised(scene.terrain)
        data = np.ascontiguousarray(norm, dtype=np.float32).reshape(nrow, ncol)
        name = f"{hf.get('name')}.bin"
        files[out / name] = np.array([nrow, ncol], dtype=np.int32).tobytes() + data.tobytes()
        del hf.attrib["elevation"]
        del hf.attrib["nrow"], hf.attrib["ncol"]  # the file says them
        hf.set("file", name)
    path = out / SCENE_FILE
    ET.indent(root)
    files[path] = (ET.tostring(root, encoding="unicode") + "\n").encode()
    write_all(files)  # the scene last: a reader never finds a scene.xml without its height field
    return path


def _exact(values) -> str:
    """Numbers that read back exactly (repr), whole ones as integers (int attributes)."""
    return " ".join(str(int(v)) if float(v).is_integer() and abs(v) < 1e15 else repr(float(v))
                    for v in values)


def _numbers(value) -> list[float] | None:
    try:
        return [float(v) for v in np.ravel(np.asarray(value, dtype=float))]
    except (TypeError, ValueError):
        return None


def _full_precision(root: ET.Element, spec) -> None:
    """Rewrite the writer's rounded numbers from the spec (repr: round-trips exactly)."""
    find = {"body": spec.body, "joint": spec.joint, "geom": spec.geom, "site": spec.site,
            "general": spec.actuator, "hfield": spec.hfield}
    for el in root.iter():
        lookup, name = find.get(el.tag), el.get("name")
        obj = lookup(name) if lookup is not None and name else None
        if obj is None:
            continue
        for attr, text in list(el.attrib.items()):
            written = text.split()
            value = _numbers(getattr(obj, attr, None)) if hasattr(obj, attr) else None
            if value is None or not written or len(value) < len(written) or _numbers(written) is None:
                continue
            el.set(attr, _exact(value[:len(written)]))
        if el.tag == "body":
            inertial = el.find("inertial")
            if inertial is not None and obj.explicitinertial:
                inertial.attrib.clear()
                inertial.set("pos", _exact(obj.ipos))
                inertial.set("mass", _exact([obj.mass]))
                inertial.set("fullinertia", _exact(obj.fullinertia))
