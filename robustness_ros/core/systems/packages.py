"""URDFs from ROS packages: ``package://pkg/path`` resolved through the ament index, and a URDF
whose meshes are ``package://`` or ``file://`` URIs made loadable by the engines.

The ament index is read as ``ament_index_python`` reads it, without importing ROS: a package
``pkg`` is installed under the first prefix on ``AMENT_PREFIX_PATH`` that has the marker file
``share/ament_index/resource_index/packages/pkg``, and its files are in ``<prefix>/share/pkg``.
pybullet and MuJoCo open mesh files by path only, so :func:`loadable_urdf` writes a copy of a
URDF with every mesh URI replaced by the file's absolute path (in a per-user cache folder,
named by the content's hash) and leaves a URDF with plain relative paths as it is.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path
from urllib.parse import unquote, urlparse

PACKAGE = "package://"


def package_share(package: str) -> Path:
    """``<prefix>/share/<package>`` of the first prefix on ``AMENT_PREFIX_PATH`` whose ament
    index lists ``package``."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for prefix in prefixes:
        if (Path(prefix) / "share" / "ament_index" / "resource_index" / "packages" / package).is_file():
            return Path(prefix) / "share" / package
    raise FileNotFoundError(f"package {package!r} is not in the ament index of AMENT_PREFIX_PATH {prefixes} "
                            "(source the workspace's install/setup.bash)")


def resolve_uri(uri: str, base: Path | None = None) -> Path:
    """The file a ``package://pkg/path``, ``file://`` or plain (relative to ``base``) name means."""
    if uri.startswith(PACKAGE):
        package, _, rest = uri[len(PACKAGE):].partition("/")
        return package_share(package) / rest
    if uri.startswith("file://"):
        return Path(unquote(urlparse(uri).path))
    path = Path(uri)
    return path if path.is_absolute() or base is None else base / path


def loadable_urdf(path: str | Path) -> Path:
    """``path``, or a cached copy of it whose ``package://`` and ``file://`` mesh names are
    absolute paths (a missing mesh file is an error naming it)."""
    path = Path(path)
    text = path.read_text()
    if PACKAGE not in text and "file://" not in text:
        return path
    root = ET.fromstring(text)
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if "://" in name:
            file = resolve_uri(name)
            if not file.is_file():
                raise FileNotFoundError(f"{path}: mesh {name!r} is not a file ({file})")
            mesh.set("filename", str(file.resolve()))
    out = ET.tostring(root, encoding="unicode")
    folder = Path(tempfile.gettempdir()) / f"robustness_ros-urdf-{os.getuid()}"
    folder.mkdir(parents=True, exist_ok=True)
    copy = folder / f"{path.stem}-{hashlib.sha256(out.encode()).hexdigest()[:16]}.urdf"
    if not copy.is_file():
        scratch = copy.with_suffix(f".{os.getpid()}.tmp")
        scratch.write_text(out)
        os.replace(scratch, copy)   # workers racing to write the same copy all see a whole file
    return copy
