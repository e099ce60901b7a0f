"""Robot models as URDF files, for every engine: where a URDF is found (:func:`resolve_urdf`)
and the ``robot_description`` a viewer needs to draw the robot a system simulates.

The URDF is the file the system loads (resolved at run time: this package's ``urdf/`` or
``pybullet_data``; for the pendulum the copy generated with the design's mass and length).
Its mesh references are relative to the URDF's folder,
which a viewer does not know, so :func:`robot_description` rewrites them as absolute
``file://`` URIs of this machine: Foxglove and RViz on the same machine find the meshes
(elsewhere, install pybullet at the same path or the robot shows without meshes).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path


def resolve_urdf(name: str) -> str:
    """A URDF path: absolute, this package's ``urdf/`` (source tree or installed share), or
    ``pybullet_data`` (in that order; its URDFs serve every engine)."""
    import pybullet_data  # the data folder only: importing it loads no physics engine

    from ..model.share import share_dirs

    places = share_dirs("urdf")
    for candidate in [Path(name), *(d / name for d in places), Path(pybullet_data.getDataPath()) / name]:
        if candidate.is_file():
            return str(candidate)
    raise FileNotFoundError(f"URDF {name!r} is neither a file, in {[str(d) for d in places]} nor in pybullet_data")


def robot_description(urdf_path: str | Path, text: str | None = None) -> str:
    """The URDF at ``urdf_path`` (or its ``text``) with every relative mesh filename made an
    absolute ``file://`` URI against the URDF's folder."""
    path = Path(urdf_path).resolve()
    root = ET.fromstring(text if text is not None else path.read_text())
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if name and "://" not in name:
            mesh.set("filename", (path.parent / name).resolve().as_uri())
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"
