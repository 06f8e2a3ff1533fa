"""The bus messages as JSON (issue 15 items 1, 3): a JSON Schema per message type, generated from
the one definition of the types (common/messages: the dataclasses, their field kinds and
`LIMITS`), and the exact conversions message <-> JSON object that an MCAP recording
(`json` message encoding, `jsonschema` schemas) and a replay use.

Exact: floats travel as JSON numbers (Python writes the shortest repr that reads back to the
same double), `floats` lists as arrays of them, the partition's packed labels (`bytes`) as a
base64 string (`contentEncoding: base64`, which Foxglove decodes). A message read back from
JSON passes the same checks as one read from the bus (messages.decode), so a replay cannot
publish what no service would accept.
"""

from __future__ import annotations

import base64
import math
from dataclasses import fields

from . import messages as M
from .errors import MessageError


def _number(kind: str, lim: M.Limit) -> dict:
    out: dict = {"type": "integer" if kind == "int" else "number"}
    if math.isfinite(lim.lo):
        out["minimum"] = int(lim.lo) if kind == "int" else lim.lo
    if math.isfinite(lim.hi):
        out["maximum"] = int(lim.hi) if kind == "int" else lim.hi
    return out


def _field_schema(kind: str, lim: M.Limit) -> dict:
    """The JSON Schema of one field of kind `kind` (messages._kind) with limit `lim`."""
    if kind in ("float", "int"):
        return _number(kind, lim)
    if kind == "str":
        out: dict = {"type": "string", "maxLength": lim.n or 256}
        if lim.choices:
            out["enum"] = list(lim.choices)
        return out
    if kind == "bytes":
        return {"type": "string", "contentEncoding": "base64",
                "description": "raw bytes, base64" + (f" (at most {lim.n})" if lim.n else "")}
    if kind == "tuple":
        return {"type": "array", "maxItems": lim.n or 16,
                "items": {"type": "string", "maxLength": M.NAME.n}}
    if kind == "floats":
        return {"type": "array", "maxItems": lim.n or 64, "items": _number("float", lim)}
    if kind == "dict":
        return {"type": "object", "description": "free-form detail (string keys)"}
    raise MessageError(f"no JSON Schema for field kind {kind}")


def header_schema() -> dict:
    hl = M.LIMITS["Header"]
    return {"type": "object", "additionalProperties": False,
            "required": ["sender", "seq", "t_mono", "t_wall"],
            "properties": {"sender": _field_schema("str", hl["sender"]),
                           "seq": _field_schema("int", hl["seq"]),
                           "t_mono": {**_field_schema("float", hl["t_mono"]),
                                      "description": "publisher's monotonic clock (s)"},
                           "t_wall": {**_field_schema("float", hl["t_wall"]),
                                      "description": "publisher's wall clock (s since 1970)"}}}


def json_schema(type_name: str) -> dict:
    """The JSON Schema (draft 2020-12) of message type `type_name`: every field of its
    dataclass, with the type and range `messages.LIMITS` gives it, and the header."""
    cls = M.TYPES.get(type_name)
    if cls is None:
        raise MessageError(f"not a message type: {type_name!r}")
    props: dict = {"hdr": header_schema()}
    for f in fields(cls):
        if f.name != "hdr":
            props[f.name] = _field_schema(M._kind(f), M.LIMITS.get(type_name, {}).get(
                f.name, M.Limit()))
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": type_name,
            "description": (cls.__doc__ or type_name).strip().splitlines()[0],
            "type": "object", "additionalProperties": False, "required": list(props),
            "properties": props}


def to_json(msg) -> dict:
    """A message as a JSON-ready dict (header under "hdr"); exact (see the module doc)."""
    name = type(msg).__name__
    if name not in M.TYPES:
        raise MessageError(f"not a message type: {name}")
    h = msg.hdr
    out: dict = {"hdr": {"sender": h.sender, "seq": h.seq, "t_mono": h.t_mono,
                         "t_wall": h.t_wall}}
    for f in fields(msg):
        if f.name == "hdr":
            continue
        v = getattr(msg, f.name)
        if isinstance(v, bytes):
            v = base64.b64encode(v).decode("ascii")
        elif isinstance(v, tuple):
            v = list(v)
        out[f.name] = v
    return out


def from_json(type_name: str, obj: dict):
    """The message of type `type_name` from its JSON object; MessageError if it is not one a
    service would accept (the bus decoder's checks: types, ranges, sizes)."""
    cls = M.TYPES.get(type_name)
    if cls is None:
        raise MessageError(f"not a message type: {type_name!r}")
    if not isinstance(obj, dict) or not isinstance(obj.get("hdr"), dict):
        raise MessageError(f"{type_name}: expected an object with a header")
    try:
        hdr = M.Header(**obj["hdr"])
        values = {}
        for f in fields(cls):
            if f.name == "hdr":
                continue
            v = obj[f.name]
            kind = M._kind(f)
            if kind == "bytes":
                v = base64.b64decode(v, validate=True) if isinstance(v, str) else v
            elif kind in ("tuple", "floats") and isinstance(v, list):
                v = tuple(v)
            values[f.name] = v
        msg = cls(hdr, **values)
    except (KeyError, TypeError, ValueError) as exc:
        raise MessageError(f"{type_name}: not a valid JSON message "
                           f"({type(exc).__name__}: {str(exc)[:80]})") from None
    return M.decode(M.encode(msg), cls)  # the bus's own checks (MessageError)
