"""Fixed-layout ROS 2 messages (``ros2msg`` schema, ``cdr`` encoding) encoded for many rows at once.

The run log's high-rate channels carry the same fields at every record instant, with arrays
whose lengths never change during a run. Their CDR bytes therefore have one fixed layout per
channel, so a whole block of messages is a numpy structured array: the columns are assigned
at once and ``tobytes()`` gives every message back to back (``MessageLayout.encode``). Reading
is the reverse (``MessageLayout.decode``), and any CDR reader (Foxglove, ``mcap_ros2``'s
decoder) reads the same bytes from the schema text (``MessageLayout.schema``).

CDR as ROS 2 writes it (XCDR1, little endian): a 4-byte encapsulation header ``00 01 00 00``,
then the fields in order, each primitive aligned to its own size counted from the end of the
header; an unbounded sequence ``float64[]`` is a uint32 length, then its elements (aligned to 8).
Field names follow ROS 2's rule (lower case, digits, single underscores: :func:`msg_field_name`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

ENCAPSULATION_CDR_LE = b"\x00\x01\x00\x00"
TIME_TYPE = "builtin_interfaces/Time"
TIME_DEFINITION = "int32 sec\nuint32 nanosec\n"
SEPARATOR = "=" * 80

_NAME_OK = re.compile(r"^[a-z](?:[a-z0-9]|_(?!_))*[a-z0-9]$|^[a-z]$")


def msg_field_name(name: str) -> str:
    """``name`` as a valid ROS 2 field name: lower case, other characters as ``_``, no double or
    trailing underscore, starting with a letter (``W_hat`` -> ``w_hat``, ``2x`` -> ``f_2x``)."""
    text = re.sub(r"[^a-z0-9]", "_", name.lower())
    text = re.sub(r"_+", "_", text).strip("_")
    if not text or not text[0].isalpha():
        text = "f_" + text if text else "f"
    return text


@dataclass(frozen=True)
class Field:
    """One field: ``kind`` is "time" (builtin_interfaces/Time), "float64", "bool", "float64[]"
    (then ``length`` elements, the same in every message of the channel) or "struct" (a nested
    message of type ``type_name``, e.g. ``mjbench_msgs/AgentState``, whose fields are ``fields``;
    in CDR its fields follow inline, each aligned as at the top level). The columns of a nested
    field are named with dots: ``agents.agent1.y_m``."""

    name: str
    kind: str
    length: int = 0
    comment: str = ""
    type_name: str = ""
    fields: tuple = ()


class MessageLayout:
    """The fixed CDR layout of one message type (see the module docstring).

    Args:
        type_name: the ROS 2 type, e.g. ``mjbench_msgs/msg/AgentState``.
        fields: the fields in order; names must already be valid (:func:`msg_field_name`).
    """

    def __init__(self, type_name: str, fields: list[Field]):
        self.type_name = type_name
        self.fields = tuple(fields)
        self._names, self._formats, self._offsets = ["encapsulation"], ["V4"], [0]
        self._length_fields = []
        self.columns: list[Field] = []  # the leaf fields, named with dots
        self.nested: dict[str, tuple] = {}  # nested type name -> its fields (for the schema)
        position = self._place(self.fields, "", 0)  # counted from the end of the encapsulation header
        self.size = 4 + position
        self.dtype = np.dtype({"names": self._names, "formats": self._formats, "offsets": self._offsets,
                               "itemsize": self.size})

    def _place(self, fields, prefix: str, position: int) -> int:
        """Lay ``fields`` out from ``position``; returns the position after them."""
        names, formats, offsets = self._names, self._formats, self._offsets
        seen = set()
        for f in fields:
            if not _NAME_OK.match(f.name):
                raise ValueError(f"{f.name!r} is not a ROS 2 field name (use msg_field_name)")
            if f.name in seen:
                raise ValueError(f"two fields named {f.name!r} in one message")
            seen.add(f.name)
            if f.kind == "struct":
                known = self.nested.get(f.type_name)
                if known is not None and _shape(known) != _shape(f.fields):
                    raise ValueError(f"nested type {f.type_name!r} defined twice with different fields")
                self.nested[f.type_name] = f.fields
                position = self._place(f.fields, prefix + f.name + ".", position)
                continue
            self.columns.append(Field(prefix + f.name, f.kind, f.length, f.comment))
            name = prefix + f.name
            if f.kind == "time":
                position = _align(position, 4)
                names += [f"{name}.sec", f"{name}.nanosec"]
                formats += ["<i4", "<u4"]
                offsets += [4 + position, 4 + position + 4]
                position += 8
            elif f.kind == "float64":
                position = _align(position, 8)
                names.append(name)
                formats.append("<f8")
                offsets.append(4 + position)
                position += 8
            elif f.kind == "bool":
                names.append(name)
                formats.append("u1")
                offsets.append(4 + position)
                position += 1
            elif f.kind == "float64[]":
                position = _align(position, 4)
                names.append(f"{name}.length")
                formats.append("<u4")
                offsets.append(4 + position)
                self._length_fields.append((f"{name}.length", f.length))
                position += 4
                if f.length:
                    position = _align(position, 8)
                    names.append(name)
                    formats.append(("<f8", (f.length,)))
                    offsets.append(4 + position)
                    position += 8 * f.length
            else:
                raise ValueError(f"unknown field kind {f.kind!r}")
        return position

    @property
    def schema(self) -> str:
        """The ``ros2msg`` schema text (the message, then each type it uses, once)."""
        text = _definition(self.fields)
        for type_name, fields in self.nested.items():
            text += f"{SEPARATOR}\nMSG: {type_name}\n{_definition(fields)}"
        if any(f.kind == "time" for f in self.columns):
            text += f"{SEPARATOR}\nMSG: {TIME_TYPE}\n{TIME_DEFINITION}"
        return text

    def encode(self, rows: int, values: dict) -> np.ndarray:
        """(rows,) structured array of the messages: ``values`` maps a field name to its column
        ((rows,), or (rows, length) for a sequence; a "time" field takes simulation time in ns,
        int64). Fields not given are zero (NaN would be the caller's choice)."""
        out = np.zeros(rows, dtype=self.dtype)
        out["encapsulation"] = np.frombuffer(ENCAPSULATION_CDR_LE, dtype="V4")[0]
        for name, length in self._length_fields:
            out[name] = length
        for f in self.columns:
            if f.name not in values:
                continue
            value = values[f.name]
            if f.kind == "time":
                ns = np.asarray(value, dtype=np.int64)
                out[f"{f.name}.sec"] = ns // 1_000_000_000
                out[f"{f.name}.nanosec"] = ns % 1_000_000_000
            elif f.kind == "float64[]":
                if f.length:
                    out[f.name] = np.asarray(value, dtype=float).reshape(rows, f.length)
            else:
                out[f.name] = value
        return out

    def decode(self, data: bytes | np.ndarray) -> dict:
        """Messages of this layout back to back (bytes) -> {field: column}; a "time" field gives
        ns (int64), a bool field bool."""
        array = np.frombuffer(data, dtype=self.dtype) if not isinstance(data, np.ndarray) else data
        out = {}
        for f in self.columns:
            if f.kind == "time":
                out[f.name] = array[f"{f.name}.sec"].astype(np.int64) * 1_000_000_000 + array[f"{f.name}.nanosec"]
            elif f.kind == "float64[]":
                out[f.name] = array[f.name].copy() if f.length else np.zeros((array.shape[0], 0))
            elif f.kind == "bool":
                out[f.name] = array[f.name] != 0
            else:
                out[f.name] = array[f.name].copy()
        return out


def _align(position: int, size: int) -> int:
    return (position + size - 1) // size * size


def _shape(fields) -> tuple:
    """What makes two definitions of a nested type the same: the names, kinds and nesting (not
    the sequences' lengths, which may differ between fields of one type)."""
    return tuple((f.name, f.kind, f.type_name, _shape(f.fields)) for f in fields)


def _definition(fields) -> str:
    lines = []
    for f in fields:
        kind = TIME_TYPE if f.kind == "time" else f.type_name if f.kind == "struct" else f.kind
        lines.append(f"{kind} {f.name}" + (f"  # {f.comment}" if f.comment else ""))
    return "\n".join(lines) + "\n"





def _definitions(blocks: list[str]) -> dict[str, str]:
    """{type name: its field lines} of the ``MSG: TYPE`` blocks after a ros2msg schema's first."""
    definitions = {}
    for block in blocks[1:]:
        lines = block.strip("\n").splitlines()
        if lines and lines[0].startswith("MSG: "):
            definitions[lines[0][5:].strip()] = "\n".join(lines[1:])
    return definitions


def layout_from_schema(type_name: str, schema: str, message: bytes | None) -> MessageLayout:
    """The fixed layout of a channel from its ``ros2msg`` schema (as :attr:`MessageLayout.schema`
    writes it: ``TYPE NAME`` lines of ``builtin_interfaces/Time``, ``float64``, ``bool``,
    ``float64[]`` and nested types defined after ``MSG:`` lines) and one of its messages (which
    gives the sequences' lengths; None: every sequence empty, for the fields alone)."""
    blocks = schema.split(SEPARATOR)
    definitions = _definitions(blocks)
    body = memoryview(message)[4:] if message is not None else None

    def parse(text: str, position: int, depth: int) -> tuple[list, int]:
        if depth > 8:
            raise ValueError(f"{type_name}: nested too deeply")
        fields = []
        for line in text.splitlines():
            line = line.split("#", 1)[0].strip()
            if not line:
                continue
            kind, name = line.split()[:2]
            if kind == TIME_TYPE:
                position = _align(position, 4) + 8
                fields.append(Field(name, "time"))
            elif kind == "float64":
                position = _align(position, 8) + 8
                fields.append(Field(name, "float64"))
            elif kind == "bool":
                position += 1
                fields.append(Field(name, "bool"))
            elif kind == "float64[]":
                position = _align(position, 4)
                length = int(np.frombuffer(body[position : position + 4], dtype="<u4")[0]) if body is not None else 0
                position += 4
                if length:
                    position = _align(position, 8) + 8 * length
                fields.append(Field(name, "float64[]", length))
            elif kind in definitions:
                inner, position = parse(definitions[kind], position, depth + 1)
                fields.append(Field(name, "struct", type_name=kind, fields=tuple(inner)))
            else:
                raise ValueError(f"{type_name}: field type {kind!r} is not one mjbench writes")
        return fields, position

    fields, _ = parse(blocks[0], 0, 0)
    return MessageLayout(type_name, fields)


def schema_paths(schema: str) -> set[str]:
    """Every leaf field of a ``ros2msg`` schema that :func:`layout_from_schema` reads, nested ones
    named with dots (``agents.agent1.y_m``), ``builtin_interfaces/Time`` as one; from the text
    alone (no message needed)."""
    return {f.name for f in layout_from_schema("", schema, None).columns}


__all__ = ["Field", "schema_paths", "MessageLayout", "msg_field_name", "layout_from_schema", "ENCAPSULATION_CDR_LE"]
