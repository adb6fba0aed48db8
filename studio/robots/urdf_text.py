"""Reading a URDF file: its XML with line numbers, checked before pinocchio sees it.

pinocchio (through urdfdom) says only "does not contain a valid URDF model" for most
mistakes, and prints the reason to the process's standard error. So a URDF is read here
first, with the line of every element kept, and checked for what urdfdom refuses: a
``<robot name>``, named and unique links and joints, a known joint type, a joint's parent
and child that exist, the ``<limit>`` a revolute or prismatic joint needs, one root link and
no link with two parents. Every refusal is a :class:`UrdfError` whose message starts
``file:line:`` (the line of the element at fault, or the parser's line and column for XML
that is not well formed).

The model the studio controls is then built from a *prepared* text
(:func:`prepared_urdf_text`):

* a ``continuous`` joint becomes a ``revolute`` joint without position limits (lower =
  upper = 0, which :class:`~studio.scene.robot.Robot` reads as "no limit"): its angle is
  one coordinate, not wrapped, so ``q`` and ``q̇`` have the same size;
* a **planar base** (:class:`PlanarBase`) adds three joints in front of the URDF's root
  link, ``base_x`` and ``base_y`` (prismatic along the world's x and y [m]) and
  ``base_yaw`` (revolute about z [rad], no position limit), with their velocity limits: a
  mobile base driven as an ideal holonomic platform.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path
from xml.parsers import expat

from studio.robots.mesh_paths import MeshPathError, confine_meshes

#: The joint types of URDF.
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
#: Largest URDF file read [bytes] (PR2's URDF, the largest of example-robot-data, is 0.4 MB).
MAX_URDF_BYTES = 8 << 20


class UrdfError(ValueError):
    """A URDF that cannot be used; the message starts with ``file:line:``."""


@dataclass(frozen=True)
class PlanarBase:
    """A mobile base moving in the world's x-y plane: joints ``base_x``, ``base_y`` [m] and
    ``base_yaw`` [rad] in front of the URDF's root link.

    Attributes:
        linear_velocity: velocity limit of ``base_x`` and ``base_y`` [m/s].
        angular_velocity: velocity limit of ``base_yaw`` [rad/s].
    """

    linear_velocity: float = 1.0
    angular_velocity: float = 1.0

    joint_names: tuple[str, str, str] = field(default=("base_x", "base_y", "base_yaw"))


@dataclass
class UrdfDocument:
    """A parsed URDF: its root element and the line of each element."""

    path: Path
    root: ET.Element
    lines: dict[int, int]

    def line_of(self, element: ET.Element) -> int:
        """The line (from 1) where ``element`` starts."""
        return self.lines.get(id(element), 1)

    def where(self, element: ET.Element) -> str:
        """``file:line`` of ``element``."""
        return f"{self.path}:{self.line_of(element)}"


def parse_urdf_text(text: bytes, path: Path) -> UrdfDocument:
    """Parse ``text`` (the content of ``path``), keeping each element's line.

    Raises:
        UrdfError: not well-formed XML (with the parser's line and column), a document type
            declaration (entities are refused), or more than :data:`MAX_URDF_BYTES`.
    """
    if len(text) > MAX_URDF_BYTES:
        raise UrdfError(f"{path}: {len(text) >> 20} MB is more than the limit of "
                        f"{MAX_URDF_BYTES >> 20} MB for a URDF file")
    builder = ET.TreeBuilder()
    lines: dict[int, int] = {}
    parser = expat.ParserCreate()

    def start(tag: str, attributes: dict[str, str]) -> None:
        element = builder.start(tag, attributes)
        lines[id(element)] = parser.CurrentLineNumber

    def doctype(*_args: object) -> None:
        raise UrdfError(f"{path}:{parser.CurrentLineNumber}: a document type declaration "
                        "(<!DOCTYPE>, entities) is not allowed in a URDF")

    parser.StartElementHandler = start
    parser.EndElementHandler = builder.end
    parser.CharacterDataHandler = builder.data
    parser.StartDoctypeDeclHandler = doctype
    try:
        parser.Parse(text, True)
    except expat.ExpatError as error:
        reason = expat.ErrorString(error.code)
        raise UrdfError(f"{path}:{error.lineno}:{error.offset + 1}: not well-formed XML: "
                        f"{reason}") from None
    root = builder.close()
    return UrdfDocument(path, root, lines)


def read_urdf(path: Path) -> UrdfDocument:
    """Read, parse and check the URDF file ``path`` (see :func:`check_urdf`).

    Raises:
        UrdfError: missing, too large, not XML or not a URDF pinocchio can load.
    """
    try:
        size = path.stat().st_size
        if size > MAX_URDF_BYTES:
            raise UrdfError(f"{path}: {size >> 20} MB is more than the limit of "
                            f"{MAX_URDF_BYTES >> 20} MB for a URDF file")
        text = path.read_bytes()
    except OSError as error:
        raise UrdfError(f"{path}: cannot read the URDF file ({error.strerror})") from None
    document = parse_urdf_text(text, path)
    check_urdf(document)
    return document


def check_urdf(document: UrdfDocument) -> None:
    """Refuse what urdfdom would refuse, naming the element's line (see the module's
    docstring)."""
    root = document.root
    if root.tag != "robot":
        raise UrdfError(f"{document.where(root)}: the root element is <{root.tag}>, "
                        "a URDF's is <robot>")
    if not root.get("name"):
        raise UrdfError(f"{document.where(root)}: <robot> has no name attribute")
    links = _named(document, "link")
    joints = _named(document, "joint")
    parent_of: dict[str, str] = {}
    for name, joint in joints.items():
        _check_joint(document, name, joint, links)
        child = _link_attribute(document, joint, "child", name, links)
        _link_attribute(document, joint, "parent", name, links)
        if child in parent_of:
            raise UrdfError(f"{document.where(joint)}: link {child!r} has two parent joints "
                            f"({parent_of[child]!r} and {name!r})")
        parent_of[child] = name
    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        raise UrdfError(
            f"{document.where(root)}: a URDF needs exactly one root link (a link that is no "
            f"joint's child); this one has {len(roots)}"
            + (f": {', '.join(roots[:5])}" if roots else " (the joints form a loop)")
        )


def _named(document: UrdfDocument, tag: str) -> dict[str, ET.Element]:
    found: dict[str, ET.Element] = {}
    for element in document.root.findall(tag):
        name = element.get("name")
        if not name:
            raise UrdfError(f"{document.where(element)}: <{tag}> has no name attribute")
        if name in found:
            raise UrdfError(f"{document.where(element)}: a second {tag} named {name!r} "
                            f"(the first is on line {document.line_of(found[name])})")
        found[name] = element
    return found


def _check_joint(document: UrdfDocument, name: str, joint: ET.Element,
                 links: dict[str, ET.Element]) -> None:
    kind = joint.get("type")
    if kind not in JOINT_TYPES:
        raise UrdfError(f"{document.where(joint)}: joint {name!r} has type {kind!r}; a URDF "
                        f"joint is one of {', '.join(JOINT_TYPES)}")
    if kind in ("revolute", "prismatic"):
        limit = joint.find("limit")
        if limit is None:
            raise UrdfError(f"{document.where(joint)}: {kind} joint {name!r} has no <limit> "
                            "(lower, upper, effort, velocity)")
        for attribute in ("effort", "velocity"):
            if limit.get(attribute) is None:
                raise UrdfError(f"{document.where(limit)}: {kind} joint {name!r}: <limit> "
                                f"has no {attribute} attribute")
        for attribute in ("lower", "upper", "effort", "velocity"):
            _number(document, limit, attribute, name)
    for tag, attribute in (("axis", "xyz"), ("origin", "xyz"), ("origin", "rpy")):
        element = joint.find(tag)
        if element is not None and element.get(attribute) is not None:
            _vector(document, element, attribute, name)


def _link_attribute(document: UrdfDocument, joint: ET.Element, tag: str, name: str,
                    links: dict[str, ET.Element]) -> str:
    element = joint.find(tag)
    link = element.get("link") if element is not None else None
    if not link:
        raise UrdfError(f"{document.where(joint)}: joint {name!r} has no <{tag} link=...>")
    if link not in links:
        at = element if element is not None else joint
        raise UrdfError(f"{document.where(at)}: joint {name!r}: {tag} link {link!r} does "
                        "not exist")
    return link


def _number(document: UrdfDocument, element: ET.Element, attribute: str, joint: str) -> None:
    text = element.get(attribute)
    if text is None:
        return  # urdfdom's default (0)
    try:
        float(text)
    except ValueError:
        raise UrdfError(f"{document.where(element)}: joint {joint!r}: <{element.tag} "
                        f"{attribute}={text!r}> is not a number") from None


def _vector(document: UrdfDocument, element: ET.Element, attribute: str, joint: str) -> None:
    parts = (element.get(attribute) or "").split()
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 3:
        raise UrdfError(f"{document.where(element)}: joint {joint!r}: <{element.tag} "
                        f"{attribute}=...> needs three numbers")


def prepared_urdf_text(document: UrdfDocument, planar_base: PlanarBase | None = None,
                       mesh_root: Path | None = None, *, meshes_must_exist: bool = False) -> str:
    """The URDF text of the controlled model: continuous joints as unlimited revolute
    joints, the planar base's joints added (see the module's docstring) and, with
    ``mesh_root``, every mesh path resolved inside that folder
    (:func:`studio.robots.mesh_paths.confine_meshes`).

    Raises:
        UrdfError: a mesh outside ``mesh_root`` (or missing, ``meshes_must_exist``).
    """
    root = _copy(document.root)
    if mesh_root is not None:
        try:
            confine_meshes(root, document.root, document.path, mesh_root,
                           must_exist=meshes_must_exist)
        except MeshPathError as error:
            raise UrdfError(f"{document.where(error.element)}: {error}") from None
    links = {link.get("name") for link in root.findall("link")}
    for joint in root.findall("joint"):
        name = joint.get("name")
        if name in links:  # pinocchio's frames would be ambiguous
            joint.set("name", renamed_joint(str(name)))
    for joint in root.findall("joint"):
        if joint.get("type") == "continuous":
            joint.set("type", "revolute")
            limit = joint.find("limit")
            if limit is None:
                limit = ET.SubElement(joint, "limit", {"effort": "0", "velocity": "0"})
            limit.set("lower", "0")
            limit.set("upper", "0")
    if planar_base is not None:
        _add_planar_base(root, planar_base)
    return ET.tostring(root, encoding="unicode")


def renamed_joint(name: str) -> str:
    """The name a joint named like a link gets in the prepared URDF."""
    return f"{name}_joint"


def root_link(root: ET.Element) -> str:
    """Name of the root link of a checked URDF."""
    children = {c.get("link") for j in root.findall("joint") for c in j.findall("child")}
    return next(str(link.get("name")) for link in root.findall("link")
                if link.get("name") not in children)


def _add_planar_base(root: ET.Element, base: PlanarBase) -> None:
    first = root_link(root)
    x_name, y_name, yaw_name = base.joint_names
    chain = [("planar_base_origin", None), (f"{x_name}_link", (x_name, "prismatic", "1 0 0")),
             (f"{y_name}_link", (y_name, "prismatic", "0 1 0")),
             (first, (yaw_name, "revolute", "0 0 1"))]
    for link, _joint in chain[:-1]:
        root.append(ET.Element("link", {"name": link}))
    for (parent, _), (child, joint) in pairwise(chain):
        assert joint is not None
        name, kind, axis = joint
        element = ET.SubElement(root, "joint", {"name": name, "type": kind})
        ET.SubElement(element, "parent", {"link": parent})
        ET.SubElement(element, "child", {"link": child})
        ET.SubElement(element, "axis", {"xyz": axis})
        velocity = base.angular_velocity if kind == "revolute" else base.linear_velocity
        ET.SubElement(element, "limit", {"lower": "0", "upper": "0", "effort": "0",
                                         "velocity": repr(float(velocity))})


def _copy(element: ET.Element) -> ET.Element:
    return ET.fromstring(ET.tostring(element))


__all__ = [
    "JOINT_TYPES",
    "MAX_URDF_BYTES",
    "PlanarBase",
    "UrdfDocument",
    "UrdfError",
    "check_urdf",
    "parse_urdf_text",
    "prepared_urdf_text",
    "read_urdf",
    "renamed_joint",
    "root_link",
]
