"""Reading DualSPHysics ``_Def.xml`` files: a lenient normaliser in front of a strict, safe lxml parse.

DualSPHysics reads its XML with a lenient parser (TinyXML) and the official example files rely on it in four ways
that a conforming XML parser rejects (reference/dualsphysics.md §1.1b):

1. comments containing ``--`` or ending in ``-``: ``<!----Phase0---->``, ``<!---Phase 1--->``,
   ``<!--cylinder--->``;
2. unescaped ``<`` and ``>`` inside attribute values:
   ``comment="Use 1 to reduce to Newtonian, <1 for shear thinning >1 for shear thickenning "``;
3. attributes without white space between them: ``value="3.55"comment="Width"`` (wavecoupling/03);
4. a comment before the ``<?xml ...?>`` declaration (main/18 Bathymetry).

:func:`normalise` rewrites exactly the first three constructs — runs of ``-`` inside a comment body become ``=``,
``<``/``>`` inside a quoted attribute value become ``&lt;``/``&gt;``, a space is put after a closing quote that is
directly followed by the next attribute name — and nothing else; :func:`parse_text` drops a declaration that
follows leading comments (replaced by its line breaks). Every line break is kept,
so the line numbers lxml reports (``element.sourceline``, syntax errors) are the lines of the file on disk.
lxml's recover mode is never used: it silently drops most of such a case.

A case file is data: :func:`parse` refuses any ``<!DOCTYPE`` (hence any entity declaration: no external entity is
resolved and no entity-expansion bomb is expanded), and the parser itself runs with ``resolve_entities=False``,
``no_network=True``, ``load_dtd=False`` and ``huge_tree=False``.
"""

from __future__ import annotations

import re
from pathlib import Path

from lxml import etree

from nnsph.errors import CaseError

# the declaration, after white space and comments only (DualSPHysics accepts a comment before it)
_DECL = re.compile(r"^(?:\s|<!--.*?-->)*(<\?xml\b[^>]*\?>)", re.DOTALL)
_ENCODING = re.compile(rb"""^(?:\s|<!--.*?-->)*<\?xml\b[^>]*\bencoding\s*=\s*["']([A-Za-z0-9._-]+)["']""", re.DOTALL)


def _fix_comment_body(body: str) -> str:
    """A comment body without ``--`` and without a trailing ``-`` (runs of two or more dashes become ``=``)."""
    body = re.sub(r"-{2,}", lambda m: "=" * len(m.group(0)), body)
    if body.endswith("-"):
        body = body[:-1] + "="
    return body


def normalise(text: str) -> str:
    """Rewrite the two lenient DualSPHysics constructs (see the module docstring); line breaks are preserved.

    >>> normalise('<!----Phase0---->')
    '<!--==Phase0==-->'
    >>> normalise('<a c="x <1 y >1"/>')
    '<a c="x &lt;1 y &gt;1"/>'
    """
    out: list[str] = []
    i, n = 0, len(text)
    while i < n:
        j = text.find("<", i)
        if j < 0:
            out.append(text[i:])
            break
        out.append(text[i:j])
        i = j
        if text.startswith("<!--", i):
            end = text.find("-->", i + 4)
            if end < 0:                       # unterminated: leave it to the strict parser to report
                out.append(text[i:])
                break
            out.append("<!--" + _fix_comment_body(text[i + 4:end]) + "-->")
            i = end + 3
        elif text.startswith("<![CDATA[", i):
            end = text.find("]]>", i)
            end = n if end < 0 else end + 3
            out.append(text[i:end])
            i = end
        elif text.startswith("<?", i):
            end = text.find("?>", i)
            end = n if end < 0 else end + 2
            out.append(text[i:end])
            i = end
        elif text.startswith("<!", i):        # <!DOCTYPE ...>: copied; parse() refuses it
            out.append("<!")
            i += 2
        else:                                 # a tag: escape < and > inside quoted attribute values
            k = i + 1
            quote = None
            buf = ["<"]
            while k < n:
                c = text[k]
                if quote:
                    if c == quote:
                        quote = None
                        buf.append(c)
                        if k + 1 < n and (text[k + 1].isalpha() or text[k + 1] == "_"):
                            buf.append(" ")   # value="3.55"comment="..": TinyXML reads the next attribute
                    elif c == "<":
                        buf.append("&lt;")
                    elif c == ">":
                        buf.append("&gt;")
                    else:
                        buf.append(c)
                elif c in "\"'":
                    quote = c
                    buf.append(c)
                elif c == ">":
                    buf.append(c)
                    k += 1
                    break
                elif c == "<":                # a '<' outside quotes: malformed; stop and let lxml report it
                    break
                else:
                    buf.append(c)
                k += 1
            out.append("".join(buf))
            i = k
    return "".join(out)


def _decode(raw: bytes, src: str) -> str:
    m = _ENCODING.match(raw)
    encoding = m.group(1).decode("ascii") if m else "utf-8"
    if raw.startswith(b"\xef\xbb\xbf"):
        raw, encoding = raw[3:], "utf-8"
    try:
        return raw.decode(encoding)
    except LookupError:
        raise CaseError(f"unknown encoding '{encoding}' in the XML declaration", src, 1) from None
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise CaseError(f"the file is not valid {encoding} text", src, line) from None


def safe_parser() -> etree.XMLParser:
    """The strict lxml parser for case files: no entity resolution, no network, no DTD, no recover mode."""
    return etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False, dtd_validation=False,
                           huge_tree=False, remove_blank_text=False, recover=False)


def parse_text(text: str, src: str = "<string>") -> etree._Element:
    """Normalise and strictly parse case XML text; returns the root element (line numbers are the text's)."""
    doctype = re.search(r"<!DOCTYPE|<!ENTITY", text, flags=re.IGNORECASE)
    if doctype:
        line = text.count("\n", 0, doctype.start()) + 1
        raise CaseError("a case file may not contain a <!DOCTYPE> or <!ENTITY> declaration (a case file is data: "
                        "no DTDs, no entities)", src, line)
    text = normalise(text)
    # lxml refuses str input that carries an encoding declaration; the text is already decoded. The declaration
    # is replaced by the line breaks it contained, so the line numbers do not move.
    m = _DECL.match(text)
    if m:
        text = text[:m.start(1)] + "\n" * m.group(1).count("\n") + text[m.end(1):]
    try:
        root = etree.fromstring(text, safe_parser())
    except etree.XMLSyntaxError as exc:
        msg = str(exc.msg or exc).split(", line ")[0]
        raise CaseError(f"malformed XML: {msg}", src, exc.lineno) from None
    for node in root.iter(etree.Entity):   # only reachable if an entity slipped through; never expanded
        raise CaseError(f"entity reference '{node.text}' is not allowed in a case file", src, node.sourceline)
    return root


def read_case_xml(path: str | Path) -> etree._Element:
    """Read and parse a ``_Def.xml`` file; :class:`CaseError` (file, line) when it cannot be read or parsed."""
    path = Path(path)
    src = str(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise CaseError("no such case file", src) from None
    except OSError as exc:
        raise CaseError(f"cannot read the case file: {exc.strerror}", src) from None
    return parse_text(_decode(raw, src), src)
