"""Reading a URDF into a :class:`~pyoppt.world.model.RobotModel`: links, joints (origins, axes,
limits), and the visual and collision geometry of each link (box, cylinder, sphere, mesh, and
the ``capsule`` that pybullet also reads).

Every mistake is a :class:`~pyoppt.world.errors.WorldFileError` naming the body and the file:
text that is not XML or whose root is not ``<robot>``, a joint between links that do not
exist, links without one root, a number that is not a number, a mesh file that is missing.
Mesh files are only located here; :mod:`pyoppt.world.meshes` reads them.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from pyoppt.world.errors import WorldFileError
from pyoppt.world.files import resolve_urdf_mesh
from pyoppt.world.model import JOINT_TYPES, Geometry, Joint, Link, RobotModel, Shape
from pyoppt.world.transforms import transform


class _Bad(Exception):
    """A problem inside the file; becomes a WorldFileError naming the body and file."""


def _floats(
    el: ET.Element | None, attr: str, n: int, default: str | None, what: str
) -> tuple[float, ...]:
    text = default if el is None else el.get(attr, default)
    if text is None:
        raise _Bad(f"{what} has no {attr!r}")
    try:
        values = tuple(float(v) for v in text.split())
    except ValueError:
        raise _Bad(f"{what}: {attr}={text!r} is not {n} number{'s' if n > 1 else ''}") from None
    if len(values) != n:
        raise _Bad(f"{what}: {attr}={text!r} is not {n} number{'s' if n > 1 else ''}")
    return values


def _origin(el: ET.Element, what: str) -> np.ndarray:
    o = el.find("origin")
    return transform(_floats(o, "xyz", 3, "0 0 0", what), _floats(o, "rpy", 3, "0 0 0", what))


def _geometry(el: ET.Element, what: str, urdf_dir: Path) -> Geometry:
    g = el.find("geometry")
    if g is None or len(g) == 0:
        raise _Bad(f"{what} has no <geometry>")
    shape = g[0]
    tag = shape.tag
    if tag == "box":
        size = _floats(shape, "size", 3, None, f"{what} <box>")
        if min(size) <= 0:
            raise _Bad(f"{what} <box>: size must be positive, not {shape.get('size')!r}")
        return Geometry("box", size)
    if tag in ("cylinder", "capsule"):
        (r,) = _floats(shape, "radius", 1, None, f"{what} <{tag}>")
        (h,) = _floats(shape, "length", 1, None, f"{what} <{tag}>")
        if r <= 0 or h <= 0:
            raise _Bad(f"{what} <{tag}>: radius and length must be positive")
        return Geometry(tag, (r, h))
    if tag == "sphere":
        (r,) = _floats(shape, "radius", 1, None, f"{what} <sphere>")
        if r <= 0:
            raise _Bad(f"{what} <sphere>: radius must be positive")
        return Geometry("sphere", (r,))
    if tag == "mesh":
        filename = shape.get("filename")
        if not filename:
            raise _Bad(f"{what} <mesh> has no filename")
        scale = _floats(shape, "scale", 3, "1 1 1", f"{what} <mesh>")
        try:
            path = resolve_urdf_mesh(filename, urdf_dir)
        except FileNotFoundError as exc:
            raise _Bad(f"{what}: {exc}") from None
        return Geometry("mesh", (), path, (scale[0], scale[1], scale[2]))
    raise _Bad(
        f"{what}: unknown geometry <{tag}>; a URDF geometry is a box, cylinder, "
        "sphere or mesh (or capsule)"
    )


def _rgba(el: ET.Element | None) -> tuple[float, ...] | None:
    text = None if el is None else el.get("rgba")
    try:
        return tuple(float(v) for v in text.split())[:4] if text else None
    except ValueError:
        return None


def _materials(root: ET.Element) -> dict[str, tuple[float, ...]]:
    out = {}
    for m in root.findall("material"):
        name, rgba = m.get("name"), _rgba(m.find("color"))
        if name and rgba is not None:
            out[name] = rgba
    return out


def _color(visual: ET.Element, materials: dict) -> tuple | None:
    m = visual.find("material")
    if m is None:
        return None
    rgba = _rgba(m.find("color"))
    return rgba if rgba is not None else materials.get(m.get("name", ""))


def _parse(text: str, urdf_dir: Path) -> tuple[str, dict[str, Link], dict[str, Joint], str]:
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise _Bad(f"not a URDF: it is not XML ({exc})") from None
    if root.tag != "robot":
        raise _Bad(f"not a URDF: the root element is <{root.tag}>, not <robot>")
    materials = _materials(root)
    links: dict[str, Link] = {}
    for el in root.findall("link"):
        name = el.get("name")
        if not name:
            raise _Bad("a <link> has no name")
        if name in links:
            raise _Bad(f"two links are called {name!r}")
        what = f"link {name!r}"
        collisions = tuple(
            Shape(_geometry(c, f"{what} <collision>", urdf_dir), _origin(c, f"{what} <collision>"))
            for c in el.findall("collision")
        )
        visuals = tuple(
            Shape(
                _geometry(v, f"{what} <visual>", urdf_dir),
                _origin(v, f"{what} <visual>"),
                _color(v, materials),
            )
            for v in el.findall("visual")
        )
        links[name] = Link(name, collisions, visuals)
    if not links:
        raise _Bad("not a URDF: it has no <link>")
    joints: dict[str, Joint] = {}
    parent_of: dict[str, str] = {}
    for el in root.findall("joint"):
        name = el.get("name")
        if not name:
            raise _Bad("a <joint> has no name")
        if name in joints:
            raise _Bad(f"two joints are called {name!r}")
        what = f"joint {name!r}"
        kind = el.get("type")
        if kind not in JOINT_TYPES:
            raise _Bad(f"{what}: type {kind!r} is not one of {', '.join(JOINT_TYPES)}")
        ends = {}
        for end in ("parent", "child"):
            e = el.find(end)
            link = None if e is None else e.get("link")
            if not link:
                raise _Bad(f"{what} has no <{end} link=...>")
            if link not in links:
                raise _Bad(f"{what}: its {end} link {link!r} is not a <link> of the file")
            ends[end] = link
        if ends["child"] in parent_of:
            raise _Bad(
                f"link {ends['child']!r} is the child of two joints "
                f"({parent_of[ends['child']]!r} and {name!r})"
            )
        parent_of[ends["child"]] = name
        axis = np.array(_floats(el.find("axis"), "xyz", 3, "1 0 0", f"{what} <axis>"))
        norm = float(np.linalg.norm(axis))
        if kind in ("revolute", "continuous", "prismatic") and norm == 0:
            raise _Bad(f"{what}: its axis is zero")
        limit = el.find("limit")
        lower = upper = None
        if kind in ("revolute", "prismatic") and limit is not None:
            (lower,) = _floats(limit, "lower", 1, "0", f"{what} <limit>")
            (upper,) = _floats(limit, "upper", 1, "0", f"{what} <limit>")
        joints[name] = Joint(
            name,
            kind,
            ends["parent"],
            ends["child"],
            _origin(el, what),
            axis / norm if norm else axis,
            -np.inf if lower is None else lower,
            np.inf if upper is None else upper,
        )
    roots = [n for n in links if n not in parent_of]
    if len(roots) != 1:
        raise _Bad(
            "not a URDF: its links do not form one tree"
            + (
                f"; links without a parent joint: {', '.join(roots)}"
                if roots
                else "; every link has a parent (a cycle)"
            )
        )
    # every link must hang from the root (no cycle off the tree)
    seen, todo = {roots[0]}, [roots[0]]
    children: dict[str, list[str]] = {}
    for j in joints.values():
        children.setdefault(j.parent, []).append(j.child)
    while todo:
        for c in children.get(todo.pop(), []):
            if c not in seen:
                seen.add(c)
                todo.append(c)
    if len(seen) != len(links):
        cut = sorted(set(links) - seen)
        raise _Bad(
            f"not a URDF: links {', '.join(cut)} are not connected to the root "
            f"{roots[0]!r} (a cycle)"
        )
    return root.get("name", ""), links, joints, roots[0]


def parse_urdf(
    text: str, source: Path | str | None = None, body: str = "", base_dir: Path | None = None
) -> RobotModel:
    """The model of a URDF text. ``source`` is the file it came from (for messages, and the
    folder relative mesh files are found in unless ``base_dir`` is given); ``body`` names the
    body in messages."""
    source = None if source is None else Path(source)
    urdf_dir = (
        base_dir if base_dir is not None else (source.parent if source is not None else Path.cwd())
    )
    try:
        name, links, joints, root = _parse(text, urdf_dir)
    except _Bad as exc:
        raise WorldFileError(
            body or (source.stem if source else "robot"), source, str(exc)
        ) from None
    return RobotModel(
        name or (source.stem if source else "robot"), links, joints, root, source, body or name
    )


def load_urdf(path: Path | str, body: str = "") -> RobotModel:
    """The model of a URDF file (see :func:`parse_urdf`)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = (
            "not found"
            if isinstance(exc, FileNotFoundError)
            else f"cannot be read ({type(exc).__name__}: {exc})"
        )
        raise WorldFileError(body or path.stem, path, f"the URDF {reason}") from None
    return parse_urdf(text, path, body)
