"""Mesh references a log can take to another machine (the log's ``/robot_description``).

A system's URDF names its meshes by absolute ``file://`` URIs of the machine that simulated
it (:mod:`...systems.urdf`). In a log each becomes a ``package://`` URI:

- a mesh inside a package's share directory in the ament index (``AMENT_PREFIX_PATH``) is
  ``package://<that package>/<path in its share directory>``: found wherever the package is
  installed;
- any other mesh (pybullet_data's Laikago) is copied beside the log, into ``meshes/`` of the
  log's directory, laid out as an ament prefix (``meshes/share/<package>/...`` with a
  package.xml and the ament index marker), as ``package://<package>/<path>``, where the
  package is the Python package holding the mesh (``pybullet_data``) or else
  ``robustness_meshes``. Copy ``meshes/`` with the logs, then point the viewer at it: Foxglove's
  ROS_PACKAGE_PATH setting ``<logs>/meshes/share``, RViz ``AMENT_PREFIX_PATH=<logs>/meshes``.

A mesh's companions (an OBJ's ``mtllib``, an MTL's texture maps) are copied with it. Each file
is copied once per log directory (again when it changed).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path
from urllib.parse import unquote, urlparse

MESH_DIR = "meshes"
FALLBACK_PACKAGE = "robustness_meshes"
PACKAGE_XML = """<?xml version="1.0"?>
<package format="3">
  <name>{name}</name>
  <version>0.0.0</version>
  <description>Meshes a robustness_ros log refers to (package://{name}/...), copied beside the log.</description>
  <maintainer email="maintainers@robustness-ros.dev">robustness_ros maintainers</maintainer>
  <license>see the meshes' origin</license>
</package>
"""


def portable_description(urdf: str, log_dir: str | os.PathLike) -> str:
    """``urdf`` with every local mesh (``file://`` URI or absolute path) as a ``package://``
    URI, copying the meshes that are in no ament package beside the log (module docstring)."""
    root = ET.fromstring(urdf)
    changed = False
    for mesh in root.iter("mesh"):
        path = _local_path(mesh.get("filename", ""))
        if path is None or not path.is_file():
            continue
        found = _in_ament_package(path)
        package, relative = found if found else _copy_beside(path, Path(log_dir) / MESH_DIR)
        mesh.set("filename", f"package://{package}/{relative.as_posix()}")
        changed = True
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n" if changed else urdf


def _local_path(uri: str) -> Path | None:
    if uri.startswith("file://"):
        return Path(unquote(urlparse(uri).path))
    if uri.startswith("/"):
        return Path(uri)
    return None


def _in_ament_package(path: Path) -> tuple[str, Path] | None:
    """(package, path in its share directory) of a file inside a package of the ament index."""
    resolved = path.resolve()
    for prefix in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        share = Path(prefix).resolve() / "share"
        try:
            package, *rest = resolved.relative_to(share).parts
        except ValueError:
            continue
        if rest and (share / "ament_index" / "resource_index" / "packages" / package).is_file():
            return package, Path(*rest)
    return None


def _origin(path: Path) -> tuple[str, Path]:
    """The package a mesh outside the ament index is filed under: the top-level Python package
    it is in (``pybullet_data``) and the path inside it, else a folder named by a hash."""
    inside = next((p for p in path.parents if (p / "__init__.py").is_file()), None)
    if inside is not None:
        while (inside.parent / "__init__.py").is_file():
            inside = inside.parent
        return inside.name, path.relative_to(inside)
    digest = hashlib.sha1(str(path.parent).encode()).hexdigest()[:8]
    return FALLBACK_PACKAGE, Path(digest) / path.name


def _copy_beside(path: Path, mesh_dir: Path) -> tuple[str, Path]:
    package, relative = _origin(path)
    share = mesh_dir / "share"
    folder = share / package / relative.parent
    if _copy(path, folder / path.name):  # new or changed: its companions too
        for companion in _companions(path):
            _copy(companion, folder / companion.name)
    manifest = share / package / "package.xml"
    if not manifest.is_file():
        manifest.write_text(PACKAGE_XML.format(name=package))
    marker = share / "ament_index" / "resource_index" / "packages" / package
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.touch()
    return package, relative


def _copy(source: Path, target: Path) -> bool:
    """Copy unless ``target`` is there with the same size; True when it copied."""
    if target.is_file() and target.stat().st_size == source.stat().st_size:
        return False
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(source, target)
    return True


def _companions(path: Path) -> list[Path]:
    """Files a mesh needs beside it: an OBJ's material libraries and their texture maps."""
    out: list[Path] = []
    for line in _lines(path) if path.suffix.lower() == ".obj" else []:
        if line.startswith("mtllib "):
            mtl = (path.parent / line.split(maxsplit=1)[1].strip()).resolve()
            if mtl.is_file() and mtl.parent == path.parent.resolve():
                out.append(mtl)
                out += [t for t in (mtl.parent / ln.split()[-1] for ln in _lines(mtl) if ln.startswith("map_"))
                        if t.is_file() and t.resolve().parent == path.parent.resolve()]
    return out


def _lines(path: Path) -> list[str]:
    try:
        return [line.strip() for line in path.read_text(errors="replace").splitlines()]
    except OSError:
        return []
