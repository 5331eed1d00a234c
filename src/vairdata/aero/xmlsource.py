"""A small XML reader that remembers the file and line of every element.

The JSBSim importer must name the element, file and line of anything it cannot
use, so the standard library's ``ElementTree`` (which drops line numbers in its C
implementation) is replaced by a thin tree built directly on ``xml.parsers.expat``.
"""

from __future__ import annotations

import xml.parsers.expat
from dataclasses import dataclass, field
from pathlib import Path

from vairdata.errors import InputError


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


def parse_xml(path: str | Path) -> XNode:
    """Parse an XML file into an :class:`XNode` tree with line numbers.

    Raises
    ------
    InputError
        If the file cannot be read or is not well-formed XML (with the line).
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read file: {exc.strerror}", path, None) from exc
    parser = xml.parsers.expat.ParserCreate()
    stack: list[XNode] = []
    root: list[XNode] = []

    def start(tag: str, attrs: dict[str, str]) -> None:
        node = XNode(tag, dict(attrs), str(path), parser.CurrentLineNumber)
        if stack:
            stack[-1].children.append(node)
        else:
            root.append(node)
        stack.append(node)

    def end(tag: str) -> None:
        stack.pop()

    def chars(text: str) -> None:
        if stack:
            stack[-1].text += text

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.CharacterDataHandler = chars
    try:
        parser.Parse(data, True)
    except xml.parsers.expat.ExpatError as exc:
        raise InputError(
            f"line {exc.lineno}: malformed XML: {xml.parsers.expat.ErrorString(exc.code)}", path, None
        ) from exc
    if not root:
        raise InputError("empty XML document", path, None)
    return root[0]
