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
    """One field: ``kind`` is "time" (builtin_interfaces/Time), "float64", "bool" or "float64[]"
    (then ``length`` elements, the same in every message of the channel)."""

    name: str
    kind: str
    length: int = 0
    comment: str = ""


class MessageLayout:
    """The fixed CDR layout of one message type (see the module docstring).

    Args:
        type_name: the ROS 2 type, e.g. ``mjbench_msgs/msg/AgentState``.
        fields: the fields in order; names must already be valid (:func:`msg_field_name`).
    """

    def __init__(self, type_name: str, fields: list[Field]):
        self.type_name = type_name
        self.fields = tuple(fields)
        names, formats, offsets = ["encapsulation"], ["V4"], [0]
        position = 0  # counted from the end of the encapsulation header
        self._length_fields = []
        for f in self.fields:
            if not _NAME_OK.match(f.name):
                raise ValueError(f"{f.name!r} is not a ROS 2 field name (use msg_field_name)")
            if f.kind == "time":
                position = _align(position, 4)
                names += [f"{f.name}.sec", f"{f.name}.nanosec"]
                formats += ["<i4", "<u4"]
                offsets += [4 + position, 4 + position + 4]
                position += 8
            elif f.kind == "float64":
                position = _align(position, 8)
                names.append(f.name)
                formats.append("<f8")
                offsets.append(4 + position)
                position += 8
            elif f.kind == "bool":
                names.append(f.name)
                formats.append("u1")
                offsets.append(4 + position)
                position += 1
            elif f.kind == "float64[]":
                position = _align(position, 4)
                names.append(f"{f.name}.length")
                formats.append("<u4")
                offsets.append(4 + position)
                self._length_fields.append((f"{f.name}.length", f.length))
                position += 4
                if f.length:
                    position = _align(position, 8)
                    names.append(f.name)
                    formats.append(("<f8", (f.length,)))
                    offsets.append(4 + position)
                    position += 8 * f.length
            else:
                raise ValueError(f"unknown field kind {f.kind!r}")
        self.size = 4 + position
        self.dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": self.size})

    @property
    def schema(self) -> str:
        """The ``ros2msg`` schema text (the message, then the definitions it uses)."""
        lines = []
        for f in self.fields:
            kind = TIME_TYPE if f.kind == "time" else f.kind
            lines.append(f"{kind} {f.name}" + (f"  # {f.comment}" if f.comment else ""))
        text = "\n".join(lines) + "\n"
        if any(f.kind == "time" for f in self.fields):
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
        for f in self.fields:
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
        for f in self.fields:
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





def layout_from_schema(type_name: str, schema: str, message: bytes) -> MessageLayout:
    """The fixed layout of a channel from its ``ros2msg`` schema (as :attr:`MessageLayout.schema`
    writes it: ``TYPE NAME`` lines, ``builtin_interfaces/Time``, ``float64``, ``bool``,
    ``float64[]``) and one of its messages (which gives the sequences' lengths)."""
    fields = []
    position = 0
    body = memoryview(message)[4:]
    for line in schema.split(SEPARATOR)[0].splitlines():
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
            length = int(np.frombuffer(body[position : position + 4], dtype="<u4")[0])
            position += 4
            if length:
                position = _align(position, 8) + 8 * length
            fields.append(Field(name, "float64[]", length))
        else:
            raise ValueError(f"{type_name}: field type {kind!r} is not one mjbench writes")
    return MessageLayout(type_name, fields)
__all__ = ["Field", "MessageLayout", "msg_field_name", "layout_from_schema", "ENCAPSULATION_CDR_LE"]
