"""Wire format: msgpack frames with a versioned schema per message kind and a CRC.

A frame is ``msgpack([kind, version, session, src, seq, stamp_ns, *fields]) + crc32``
(4 bytes, big-endian, over the msgpack part); ``src`` identifies the sending
process's incarnation, so that a restarted peer's new sequence is recognised
as such and not taken for duplicates.  ``docs/wire.md`` lists every
kind and field.  :func:`decode` validates everything — integrity, kind,
version, session, types, finiteness and ranges — and raises
:class:`InvalidMessage` naming what was wrong; receivers drop and count such a
message, never act on it.  The CRC is what catches the relay's bit flips
(``corrupt_pct``): a flipped mantissa bit would otherwise be a valid float.
"""

from __future__ import annotations

import math
import zlib
from typing import Any, NamedTuple

import msgpack

from .messages import (BackwardPacket, DeviceForce, DeviceState, ForwardPacket, OperatorDisplay, OperatorIntent,
                       RobotCommand, RobotState)

#: physical sanity bounds of the validated fields (far above the scenario's range)
V_MAX_MPS = 1e3
F_MAX_N = 1e6
E_MAX_J = 1e12
W_MAX_SQRTW = 1e6     #: wave variables, √W
X_MAX_M = 1e3         #: a device's position
N_MAX = 1 << 53


#: why a frame was rejected: the stable keys receivers count by (the text has the detail)
REASONS = ("too short", "crc", "not msgpack", "not a frame", "unknown kind", "wrong kind", "version",
           "session", "field count", "type", "not finite", "out of range", "malformed")


class InvalidMessage(ValueError):
    """A received frame that fails validation; the text says why, ``reason`` is one of :data:`REASONS`."""

    def __init__(self, text: str, reason: str = "malformed"):
        super().__init__(text)
        self.reason = reason


class Envelope(NamedTuple):
    kind: str
    session: str
    src: int        #: the sender's incarnation (random per process start)
    seq: int
    stamp_ns: int
    body: Any       #: ForwardPacket, BackwardPacket or a control dict


def _int(name: str, v: Any, lo: int, hi: int = N_MAX) -> int:
    if type(v) is not int:
        raise InvalidMessage(f"{name}: expected an integer, got {type(v).__name__}", "type")
    if not lo <= v <= hi:
        raise InvalidMessage(f"{name} = {v} out of range [{lo}, {hi}]", "out of range")
    return v


def _float(name: str, v: Any, bound: float) -> float:
    if type(v) is not float:
        if type(v) is int:
            v = float(v)
        else:
            raise InvalidMessage(f"{name}: expected a number, got {type(v).__name__}", "type")
    if not math.isfinite(v):
        raise InvalidMessage(f"{name} = {v!r} not finite", "not finite")
    if abs(v) > bound:
        raise InvalidMessage(f"{name} = {v!r} beyond ±{bound:g}", "out of range")
    return v


def _fwd(f: list) -> ForwardPacket:
    # the common case in one test: every field of its type, finite and in range (NaN fails
    # every comparison); anything else goes through the checks that name what is wrong
    if (len(f) == 5 and type(f[0]) is int and 0 <= f[0] <= N_MAX and type(f[1]) is float
            and type(f[2]) is float and type(f[3]) is float and type(f[4]) is float
            and -V_MAX_MPS <= f[1] <= V_MAX_MPS and -V_MAX_MPS <= f[2] <= V_MAX_MPS
            and 0.0 <= f[3] <= E_MAX_J and -W_MAX_SQRTW <= f[4] <= W_MAX_SQRTW):
        return ForwardPacket(*f)
    if len(f) != 5:
        raise InvalidMessage(f"fwd: expected 5 fields, got {len(f)}", "field count")
    return ForwardPacket(_int("n", f[0], 0), _float("v_m_mps", f[1], V_MAX_MPS),
                         _float("v_pc_mps", f[2], V_MAX_MPS), _monotone("E_in_J", f[3]),
                         _float("u_sqrtW", f[4], W_MAX_SQRTW))


def _bwd(f: list) -> BackwardPacket:
    if (len(f) == 11 and type(f[0]) is int and type(f[3]) is int and 0 <= f[0] <= N_MAX
            and -1 <= f[3] <= f[0] and type(f[1]) is float and type(f[2]) is float
            and type(f[4]) is float and type(f[5]) is float and type(f[6]) is float
            and type(f[7]) is float and type(f[8]) is float and type(f[9]) is float
            and -F_MAX_N <= f[1] <= F_MAX_N and -V_MAX_MPS <= f[2] <= V_MAX_MPS
            and -V_MAX_MPS <= f[4] <= V_MAX_MPS and -E_MAX_J <= f[5] <= E_MAX_J
            and -E_MAX_J <= f[6] <= E_MAX_J and 0.0 <= f[7] <= E_MAX_J
            and -W_MAX_SQRTW <= f[8] <= W_MAX_SQRTW and 0.0 <= f[9] <= E_MAX_J
            and type(f[10]) is float and -X_MAX_M <= f[10] <= X_MAX_M):
        return BackwardPacket(*f)           # as _fwd: the common case in one test
    if len(f) != 11:
        raise InvalidMessage(f"bwd: expected 11 fields, got {len(f)}", "field count")
    n = _int("n", f[0], 0)
    E_in, E_out = _monotone("E_in_J", f[7]), _monotone("E_out_J", f[9])
    return BackwardPacket(n, _float("f_s_N", f[1], F_MAX_N), _float("v_s_mps", f[2], V_MAX_MPS),
                          _int("prev_applied_n", f[3], -1, n), _float("prev_v_sd_mps", f[4], V_MAX_MPS),
                          _float("E_s_J", f[5], E_MAX_J), _float("E_s_cont_J", f[6], E_MAX_J),
                          E_in, _float("prev_v_sqrtW", f[8], W_MAX_SQRTW), E_out, _float("x_s_m", f[10], X_MAX_M))


def _monotone(name: str, v: Any) -> float:
    """A port's input or output energy: a finite number ≥ 0 (it grows from 0)."""
    e = _float(name, v, E_MAX_J)
    if e < 0.0:
        raise InvalidMessage(f"{name} = {e!r} negative (a port's input or output energy is monotone from 0)",
                             "out of range")
    return e


def _bool(name: str, v: Any) -> bool:
    if type(v) is not bool:
        raise InvalidMessage(f"{name}: expected true or false, got {type(v).__name__}", "type")
    return v


def _nil_or(check: Any, name: str, v: Any, *bound: float) -> Any:
    """``None`` for nil (a field a sender may leave out), else ``check(name, v, *bound)``."""
    return None if v is None else check(name, v, *bound)


def _dst(f: list) -> DeviceState:
    if len(f) != 4:
        raise InvalidMessage(f"dst: expected 4 fields, got {len(f)}", "field count")
    f_h = _nil_or(_float, "f_h_N", f[2], F_MAX_N)                          # nil: not measured
    return DeviceState(_float("x_m_m", f[0], X_MAX_M), _float("v_m_mps", f[1], V_MAX_MPS),
                       math.nan if f_h is None else f_h,
                       _int("applied_n", f[3], -1))


def _dfc(f: list) -> DeviceForce:
    if len(f) != 3:
        raise InvalidMessage(f"dfc: expected 3 fields, got {len(f)}", "field count")
    return DeviceForce(_int("n", f[0], 0), _float("f_m_N", f[1], F_MAX_N), _bool("safe", f[2]))


def _rst(f: list) -> RobotState:
    if len(f) != 7:
        raise InvalidMessage(f"rst: expected 7 fields, got {len(f)}", "field count")
    return RobotState(_float("x_s_m", f[0], X_MAX_M), _float("v_s_mps", f[1], V_MAX_MPS),
                      _float("f_s_N", f[2], F_MAX_N), _float("impulse_Ns", f[3], E_MAX_J),
                      _int("applied_n", f[4], -1), _bool("contact", f[5]),
                      _nil_or(_float, "work_J", f[6], E_MAX_J))                # nil: not reported


def _rcm(f: list) -> RobotCommand:
    if len(f) != 4:
        raise InvalidMessage(f"rcm: expected 4 fields, got {len(f)}", "field count")
    return RobotCommand(_int("n", f[0], 0), _float("v_sd_mps", f[1], V_MAX_MPS), _bool("safe", f[2]),
                        _nil_or(_monotone, "allowance_J", f[3]))                # an input energy; nil: no guard


def _opi(f: list) -> OperatorIntent:
    if len(f) != 3:
        raise InvalidMessage(f"opi: expected 3 fields, got {len(f)}", "field count")
    return OperatorIntent(_float("x_cmd_m", f[0], X_MAX_M), _float("v_cmd_mps", f[1], V_MAX_MPS),
                          _int("stamp_ns", f[2], 0, 1 << 63))


def _opd(f: list) -> OperatorDisplay:
    if len(f) != 6:
        raise InvalidMessage(f"opd: expected 6 fields, got {len(f)}", "field count")
    return OperatorDisplay(_int("n", f[0], 0), _float("f_m_N", f[1], F_MAX_N), _float("x_m_m", f[2], X_MAX_M),
                           _float("x_s_m", f[3], X_MAX_M), _float("W_J", f[4], E_MAX_J),
                           _float("x_cmd_m", f[5], X_MAX_M))


_START_KEYS = {"t0_ns": (0, 1 << 63), "dt_ns": (10_000, 1_000_000_000),
               "n_ticks": (1, 20_000_000), "playout_ticks": (0, 10_000_000)}


def _ctl(f: list) -> dict:
    if len(f) != 1 or not isinstance(f[0], dict):
        raise InvalidMessage("ctl: expected one map", "field count")
    body = f[0]
    if not all(isinstance(k, str) for k in body):
        raise InvalidMessage("ctl: keys must be strings", "type")
    if body.get("cmd") == "start":
        for key, (lo, hi) in _START_KEYS.items():
            _int(f"start.{key}", body.get(key), lo, hi)
    return body


#: kind → (schema version, field encoder, field decoder)
SCHEMAS = {
    "fwd": (3, lambda b: [b.n, b.v_m_mps, b.v_pc_mps, b.E_in_J, b.u_sqrtW], _fwd),
    "bwd": (5, lambda b: [b.n, b.f_s_N, b.v_s_mps, b.prev_applied_n, b.prev_v_sd_mps,
                          b.E_s_J, b.E_s_cont_J, b.E_in_J, b.prev_v_sqrtW, b.E_out_J, b.x_s_m], _bwd),
    "ctl": (3, lambda b: [b], _ctl),
    # the device contract (docs/devices.md): its state in, the force to display out
    "dst": (1, lambda b: [b.x_m_m, b.v_m_mps, None if b.f_h_N != b.f_h_N else b.f_h_N, b.applied_n], _dst),
    "dfc": (1, lambda b: [b.n, b.f_m_N, b.safe], _dfc),
    # the live operator (docs/devices.md): the command's samples in, what the page shows out
    "opi": (1, lambda b: [b.x_cmd_m, b.v_cmd_mps, b.stamp_ns], _opi),
    "opd": (1, lambda b: [b.n, b.f_m_N, b.x_m_m, b.x_s_m, b.W_J, b.x_cmd_m], _opd),
    # the robot contract (docs/devices.md): the arm's state in, the velocity command out, at the slave
    "rst": (2, lambda b: [b.x_s_m, b.v_s_mps, b.f_s_N, b.impulse_Ns, b.applied_n, b.contact, b.work_J], _rst),
    "rcm": (2, lambda b: [b.n, b.v_sd_mps, b.safe, b.allowance_J], _rcm),
}


#: largest source id (unsigned 32 bits)
SRC_MAX = (1 << 32) - 1
_HEADER = 6


def encode(kind: str, session: str, seq: int, stamp_ns: int, body: Any, src: int = 0) -> bytes:
    """One frame; ``body`` is a ForwardPacket, BackwardPacket or (ctl) a dict; ``src`` the sender's id."""
    version, fields, _ = SCHEMAS[kind]
    payload = msgpack.packb([kind, version, session, src, seq, stamp_ns, *fields(body)],
                            use_bin_type=True)
    return payload + zlib.crc32(payload).to_bytes(4, "big")


def decode(frame: bytes, *, session: str | None = None, kind: str | None = None) -> Envelope:
    """Validate and decode one frame; raise :class:`InvalidMessage` if anything is off."""
    if len(frame) < 5:
        raise InvalidMessage(f"frame of {len(frame)} bytes is too short", "too short")
    payload, crc = frame[:-4], frame[-4:]
    if zlib.crc32(payload).to_bytes(4, "big") != crc:
        raise InvalidMessage("CRC mismatch (corrupted in transit)", "crc")
    try:
        items = msgpack.unpackb(payload, raw=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises several types for malformed input
        raise InvalidMessage(f"not msgpack: {exc}", "not msgpack") from None
    if not isinstance(items, list) or len(items) < _HEADER:
        raise InvalidMessage("not a tdpc-net frame (expected an array header)", "not a frame")
    k, version, sess, src, seq, stamp = items[:_HEADER]
    if not isinstance(k, str) or k not in SCHEMAS:
        raise InvalidMessage(f"unknown kind {k!r}"[:80], "unknown kind")
    if kind is not None and k != kind:
        raise InvalidMessage(f"kind {k!r} where {kind!r} was expected", "wrong kind")
    if type(version) is not int or version != SCHEMAS[k][0]:
        raise InvalidMessage(f"{k} schema version {version!r}, this build speaks {SCHEMAS[k][0]}", "version")
    if not isinstance(sess, str):
        raise InvalidMessage("session: expected a string", "session")
    if session is not None and sess != session:
        raise InvalidMessage(f"session {sess!r}, expected {session!r}", "session")
    try:
        if not (type(src) is int and 0 <= src <= SRC_MAX and type(seq) is int and 0 <= seq <= N_MAX
                and type(stamp) is int and 0 <= stamp <= 1 << 63):      # else: which one, and why
            src, seq, stamp = _int("src", src, 0, SRC_MAX), _int("seq", seq, 0), _int("stamp_ns", stamp, 0, 1 << 63)
        return Envelope(k, sess, src, seq, stamp, SCHEMAS[k][2](items[_HEADER:]))
    except InvalidMessage:
        raise
    except Exception as exc:  # any other surprise in a field is still just an invalid frame
        raise InvalidMessage(f"{k}: malformed field ({type(exc).__name__})") from None


def flip_bit(frame: bytes, token: int) -> bytes:
    """The relay's corruption: flip bit ``token mod (8·len)`` of the frame."""
    bit = token % (8 * len(frame))
    out = bytearray(frame)
    out[bit // 8] ^= 1 << (bit % 8)
    return bytes(out)
