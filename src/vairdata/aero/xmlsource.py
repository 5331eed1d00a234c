"""A small XML reader that remembers the file and line of every element.

The JSBSim importer must name the element, file and line of anything it cannot
use, so the standard library's ``ElementTree`` (which drops line numbers in its C
implementation) is replaced by a thin tree built directly on ``xml.parsers.expat``.

Hardening (docs/reliability.md, "Vehicle files"): a document that declares an entity
(internal, external or parameter: billion laughs, XXE) is refused at the declaration,
before anything is expanded; external entities and DTDs are never fetched; element text
is collected in pieces and joined once, so parsing takes time in proportion to the
file's size; files larger than :data:`MAX_XML_BYTES` and elements nested deeper than
:data:`MAX_XML_DEPTH` are refused.
"""

from __future__ import annotations

import xml.parsers.expat
from dataclasses import dataclass, field
from pathlib import Path

from vairdata.errors import InputError

MAX_XML_BYTES = 64 * 1024 * 1024
"""Largest vehicle XML file read (the biggest JSBSim aircraft files are a few hundred kB)."""
MAX_XML_DEPTH = 256
"""Deepest element nesting accepted (JSBSim aircraft nest a few tens of levels)."""


class _RefusedError(Exception):
    """Raised from a parser callback to stop at once (a declared entity, too deep)."""

    def __init__(self, line: int, message: str) -> None:
        super().__init__(message)
        self.line = line
        self.message = message


@dataclass
class XNode:
    """One XML element: tag, attributes, text, children and where it came from."""

    tag: str
    attrib: dict[str, str]
    file: str
    line: int
    text: str = ""
    children: list[XNode] = field(default_factory=list)

    def find(self, tag: str) -> XNode | None:
        """First child with this tag, or None."""
        for c in self.children:
            if c.tag == tag:
                return c
        return None

    def findall(self, tag: str) -> list[XNode]:
        """All children with this tag."""
        return [c for c in self.children if c.tag == tag]

    def iter(self, tag: str | None = None) -> list[XNode]:
        """This element and all its descendants (depth first), optionally filtered by tag."""
        out: list[XNode] = []
        stack = [self]
        while stack:
            node = stack.pop()
            if tag is None or node.tag == tag:
                out.append(node)
            stack.extend(reversed(node.children))
        return out

    @property
    def where(self) -> str:
        """``file:line`` of this element."""
        return f"{self.file}:{self.line}"

    def error(self, message: str) -> InputError:
        """An :class:`InputError` naming this element, its file and its line."""
        return InputError(f"line {self.line}: <{self.tag}>: {message}", self.file, self.tag)


def read_limited(path: Path, limit: int = MAX_XML_BYTES) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes.

    A missing file and an unreadable one get the same message; a pipe, a device or a
    directory is refused without being read.
    """
    import os
    import stat

    try:
        st = os.stat(path)
    except OSError as exc:
        raise InputError("cannot read file (missing or unreadable)", path, None) from exc
    if not stat.S_ISREG(st.st_mode):
        raise InputError("not a regular file (a pipe, device or directory is not read)", path, None)
    if st.st_size > limit:
        raise InputError(f"file too large ({st.st_size} bytes; at most {limit})", path, None)
    try:
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise InputError("cannot read file (missing or unreadable)", path, None) from exc
    if len(data) > limit:
        raise InputError(f"file too large (more than {limit} bytes)", path, None)
    return data


def check_no_entities(data: bytes, path: str | Path) -> None:
    """Raise :class:`InputError` if the XML ``data`` declares an entity or is malformed.

    For readers that use :mod:`xml.etree.ElementTree` on a vehicle's other files: run this
    first, so that entity expansion is refused at once.
    """
    _parse_bytes(data, Path(path), build=False)


def parse_xml(path: str | Path) -> XNode:
    """Parse an XML file into an :class:`XNode` tree with line numbers.

    Raises
    ------
    InputError
        If the file cannot be read or is not well-formed XML (with the line), declares
        an entity (refused, never expanded), is too large or nested too deep.
    """
    path = Path(path)
    data = read_limited(path)
    root = _parse_bytes(data, path, build=True)
    assert root is not None
    return root


def _parse_bytes(data: bytes, path: Path, build: bool) -> XNode | None:
    parser = xml.parsers.expat.ParserCreate()
    # Never read an external DTD or parameter entity (the default, made explicit).
    parser.SetParamEntityParsing(xml.parsers.expat.XML_PARAM_ENTITY_PARSING_NEVER)
    stack: list[XNode] = []
    texts: list[list[str]] = []
    root: list[XNode] = []
    depth = [0]

    def entity_decl(name: str, is_parameter: int, *_args: object) -> None:
        kind = "parameter entity" if is_parameter else "entity"
        raise _RefusedError(parser.CurrentLineNumber,
                            f"declares the {kind} {name!r}: entities are not accepted")

    def unparsed_entity(name: str, *_args: object) -> None:
        raise _RefusedError(parser.CurrentLineNumber,
                            f"declares the entity {name!r}: entities are not accepted")

    def external_ref(*_args: object) -> int:
        raise _RefusedError(parser.CurrentLineNumber,
                            "refers to an external entity: not accepted")

    def start(tag: str, attrs: dict[str, str]) -> None:
        depth[0] += 1
        if depth[0] > MAX_XML_DEPTH:
            raise _RefusedError(parser.CurrentLineNumber,
                                f"elements nested deeper than {MAX_XML_DEPTH} levels")
        if not build:
            return
        node = XNode(tag, dict(attrs), str(path), parser.CurrentLineNumber)
        if stack:
            stack[-1].children.append(node)
        else:
            root.append(node)
        stack.append(node)
        texts.append([])

    def end(tag: str) -> None:
        depth[0] -= 1
        if not build:
            return
        node = stack.pop()
        pieces = texts.pop()
        if pieces:
            node.text = "".join(pieces)  # joined once: linear in the text's length

    def chars(text: str) -> None:
        if texts:
            texts[-1].append(text)

    parser.EntityDeclHandler = entity_decl
    parser.UnparsedEntityDeclHandler = unparsed_entity
    parser.ExternalEntityRefHandler = external_ref
    parser.StartElementHandler = start
    parser.EndElementHandler = end
    if build:
        parser.CharacterDataHandler = chars
    try:
        parser.Parse(data, True)
    except _RefusedError as exc:
        raise InputError(f"line {exc.line}: {exc.message}", path, None) from None
    except xml.parsers.expat.ExpatError as exc:
        raise InputError(
            f"line {exc.lineno}: malformed XML: {xml.parsers.expat.ErrorString(exc.code)}", path, None
        ) from exc
    if build and not root:
        raise InputError("empty XML document", path, None)
    return root[0] if build else None
