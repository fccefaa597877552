import math

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tdpc_net import wire
from tdpc_net.messages import (BackwardPacket, DeviceForce, DeviceState, ForwardPacket, OperatorDisplay, OperatorIntent,
                               RobotCommand, RobotState)
from tdpc_net.wire import InvalidMessage

FWD = ForwardPacket(12, 0.125, -0.02, 0.5, -0.3)
BWD = BackwardPacket(7, 0.3, -0.1, 6, 0.11, 0.02, 0.021, 0.04, 0.2, 0.0, 0.013)


def test_round_trip_of_every_kind():
    for kind, body in (("fwd", FWD), ("bwd", BWD), ("ctl", {"cmd": "start", "t0_ns": 5, "dt_ns": 10_000_000, "n_ticks": 100, "playout_ticks": 20}),
                       ("dst", DeviceState(0.01, -0.2, 0.5, 41)), ("dfc", DeviceForce(42, -0.3, False)),
                       ("opi", OperatorIntent(0.02, 0.1, 1_797_000_000_000_000_000)),
                       ("opd", OperatorDisplay(9, 0.4, 0.01, 0.008, 0.002, 0.011)),
                       ("rst", RobotState(0.02, 0.1, 1.5, 0.03, 40, True)), ("rcm", RobotCommand(41, -0.05, False)),
                       ("rst", RobotState(0.02, 0.1, 1.5, 0.03, 40, True, 0.0125)),
                       ("rcm", RobotCommand(41, -0.05, False, 0.0042))):
        env = wire.decode(wire.encode(kind, "s1", 3, 99, body, src=77), session="s1", kind=kind)
        assert (env.kind, env.session, env.src, env.seq, env.stamp_ns, env.body) == (kind, "s1", 77, 3, 99, body)


def test_every_single_bit_flip_is_caught():
    frame = wire.encode("bwd", "s1", 3, 99, BWD)
    for bit in range(8 * len(frame)):
        with pytest.raises(InvalidMessage):
            wire.decode(wire.flip_bit(frame, bit), session="s1")


def frame_of(items):
    payload = msgpack.packb(items, use_bin_type=True)
    import zlib
    return payload + zlib.crc32(payload).to_bytes(4, "big")


@pytest.mark.parametrize("items, match, reason", [
    (["fwd", 2, "s", 0, 0, 0, 1, 0.0, 0.0], r"fwd schema version 2, this build speaks 3", "version"),
    (["xyz", 3, "s", 0, 0, 0], r"unknown kind 'xyz'", "unknown kind"),
    (["fwd", 3, "other", 0, 0, 0, 1, 0.0, 0.0, 0.0, 0.0], r"session 'other', expected 's'", "session"),
    (["fwd", 3, "s", 0, -1, 0, 1, 0.0, 0.0, 0.0, 0.0], r"seq = -1 out of range", "out of range"),
    (["fwd", 3, "s", -1, 0, 0, 1, 0.0, 0.0, 0.0, 0.0], r"src = -1 out of range", "out of range"),
    (["fwd", 3, "s", 0, 0, 0, 1, math.nan, 0.0, 0.0, 0.0], r"v_m_mps = nan not finite", "not finite"),
    (["fwd", 3, "s", 0, 0, 0, 1, 0.0, -math.inf, 0.0, 0.0], r"v_pc_mps = -inf not finite", "not finite"),
    (["fwd", 3, "s", 0, 0, 0, 1, 1e308, 0.0, 0.0, 0.0], r"v_m_mps = 1e\+308 beyond ±1000", "out of range"),
    (["fwd", 3, "s", 0, 0, 0, "1", 0.0, 0.0, 0.0, 0.0], r"n: expected an integer, got str", "type"),
    (["fwd", 3, "s", 0, 0, 0, 1, 0.0, 0.0], r"fwd: expected 5 fields, got 3", "field count"),
    (["fwd", 3, "s", 0, 0, 0, 1, 0.0, 0.0, -0.5, 0.0], r"E_in_J = -0.5 negative", "out of range"),
    (["fwd", 3, "s", 0, 0, 0, 1, 0.0, 0.0, 0.0, math.inf], r"u_sqrtW = inf not finite", "not finite"),
    (["bwd", 5, "s", 0, 0, 0, 4, 0.1, 0.0, 5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], r"prev_applied_n = 5 out of range \[-1, 4\]",
     "out of range"),
    (["bwd", 5, "s", 0, 0, 0, 4, 0.1, 0.0, 3, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0], r"E_in_J = -1.0 negative", "out of range"),
    (["bwd", 5, "s", 0, 0, 0, 4, 0.1, 0.0, 3, 0.0, 0.0, 0.0, 0.0, 1e7, 0.0, 0.0], r"prev_v_sqrtW = 10000000.0 beyond ±1e\+06", "out of range"),
    (["bwd", 5, "s", 0, 0, 0, 4, 0.1, 0.0, 3, 0.0, 0.0, 0.0, 0.0, 0.0, -2.0, 0.0], r"E_out_J = -2.0 negative", "out of range"),
    (["bwd", 5, "s", 0, 0, 0, 4, 0.1, 0.0, 3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -5e3], r"x_s_m = -5000.0 beyond ±1000", "out of range"),
    (["bwd", 4, "s", 0, 0, 0, 4, 0.1, 0.0, 3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], r"bwd schema version 4, this build speaks 5",
     "version"),
    (["bwd", 5, "s", 0, 0, 0, 4, 0.1, 0.0, 3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], r"bwd: expected 11 fields, got 10", "field count"),
    ({"a": 1}, r"not a tdpc-net frame", "not a frame"),
    (["dst", 1, "s", 0, 0, 0, 0.0, 0.0, None], r"dst: expected 4 fields, got 3", "field count"),
    (["dst", 1, "s", 0, 0, 0, 2e3, 0.0, None, -1], r"x_m_m = 2000.0 beyond ±1000", "out of range"),
    (["dst", 1, "s", 0, 0, 0, 0.0, math.nan, None, -1], r"v_m_mps = nan not finite", "not finite"),
    (["dst", 1, "s", 0, 0, 0, 0.0, 0.0, "1", -1], r"f_h_N: expected a number, got str", "type"),
    (["dst", 1, "s", 0, 0, 0, 0.0, 0.0, None, -2], r"applied_n = -2 out of range", "out of range"),
    (["dst", 2, "s", 0, 0, 0, 0.0, 0.0, None, -1], r"dst schema version 2, this build speaks 1", "version"),
    (["dfc", 1, "s", 0, 0, 0, 3, 0.1, 1], r"safe: expected true or false, got int", "type"),
    (["dfc", 1, "s", 0, 0, 0, 3, math.inf, False], r"f_m_N = inf not finite", "not finite"),
    (["dfc", 1, "s", 0, 0, 0, -3, 0.1, False], r"n = -3 out of range", "out of range"),
    (["opi", 1, "s", 0, 0, 0, 0.01, 0.0], r"opi: expected 3 fields, got 2", "field count"),
    (["opi", 1, "s", 0, 0, 0, 0.01, math.nan, 5], r"v_cmd_mps = nan not finite", "not finite"),
    (["opi", 1, "s", 0, 0, 0, 0.01, 0.0, 5.0], r"stamp_ns: expected an integer, got float", "type"),
    (["opd", 1, "s", 0, 0, 0, 1, 0.0, 0.0, 0.0, 0.0], r"opd: expected 6 fields, got 5", "field count"),
    (["rst", 2, "s", 0, 0, 0, 0.0, 0.0, 0.0, 0.0, -1, 1, None], r"contact: expected true or false, got int", "type"),
    (["rst", 2, "s", 0, 0, 0, 0.0, 0.0, math.inf, 0.0, -1, True, None], r"f_s_N = inf not finite", "not finite"),
    (["rst", 2, "s", 0, 0, 0, 0.0, 0.0, 0.0, 0.0, -1, True, "1"], r"work_J: expected a number, got str", "type"),
    (["rst", 2, "s", 0, 0, 0, 0.0, 0.0, 0.0, 0.0, -1, True], r"rst: expected 7 fields, got 6", "field count"),
    (["rcm", 2, "s", 0, 0, 0, 1, 2e3, False, None], r"v_sd_mps = 2000.0 beyond ±1000", "out of range"),
    (["rcm", 2, "s", 0, 0, 0, 1, 0.1, False, -1.0],
     r"allowance_J = -1.0 negative \(a port's input or output energy is monotone", "out of range"),
    (["fwd", 3, "s", 0, 0, 0, True, 0.0, 0.0, 0.0, 0.0], r"n: expected an integer, got bool", "type"),
])
def test_invalid_content_is_named(items, match, reason):
    with pytest.raises(InvalidMessage, match=match) as err:
        wire.decode(frame_of(items), session="s")
    assert err.value.reason == reason and reason in wire.REASONS


def test_wrong_kind_short_frame_and_garbage():
    with pytest.raises(InvalidMessage, match="kind 'fwd' where 'bwd' was expected"):
        wire.decode(wire.encode("fwd", "s", 0, 0, FWD), kind="bwd")
    with pytest.raises(InvalidMessage, match="too short"):
        wire.decode(b"\x01\x02")
    with pytest.raises(InvalidMessage, match="CRC mismatch"):
        wire.decode(b"\x00" * 40)


@settings(max_examples=500, deadline=None)
@given(st.binary(min_size=0, max_size=80))
def test_arbitrary_bytes_never_crash_the_decoder(data):
    try:
        wire.decode(data)
    except InvalidMessage:
        pass


@settings(max_examples=300, deadline=None)
@given(st.lists(st.one_of(st.integers(-(1 << 63), (1 << 64) - 1), st.floats(), st.text(max_size=5), st.none(),
                          st.binary(max_size=5)), max_size=10))
def test_arbitrary_valid_msgpack_never_crashes_the_decoder(items):
    try:
        wire.decode(frame_of(items))
    except InvalidMessage:
        pass


scalars = st.one_of(st.integers(-(1 << 63), (1 << 64) - 1), st.floats(), st.text(max_size=5),
                    st.none(), st.booleans(), st.binary(max_size=5))
nested = st.recursive(scalars, lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=3), c, max_size=3),
                      max_leaves=12)


@settings(max_examples=800, deadline=None)
@given(kind=st.one_of(st.sampled_from(["fwd", "bwd", "ctl", "dst", "dfc", "opi", "opd", "rst", "rcm"]), nested),
       version=st.one_of(st.just(3), st.just(1), nested),
       rest=st.lists(nested, max_size=9))
def test_crc_valid_frames_with_anything_in_any_field_never_crash(kind, version, rest):
    try:
        wire.decode(frame_of([kind, version, "s", 0, 0, 0, *rest]), session="s")
    except InvalidMessage as exc:
        assert exc.reason in wire.REASONS


@pytest.mark.parametrize("body, match", [
    ({"cmd": "start"}, r"start\.t0_ns: expected an integer, got NoneType"),
    ({"cmd": "start", "t0_ns": 5, "dt_ns": 10_000_000, "n_ticks": 10**9, "playout_ticks": 0},
     r"start\.n_ticks = 1000000000 out of range"),
    ({"cmd": "start", "t0_ns": 5, "dt_ns": 10_000_000, "n_ticks": 10, "playout_ticks": -1},
     r"start\.playout_ticks = -1 out of range"),
])
def test_a_start_message_is_validated(body, match):
    with pytest.raises(InvalidMessage, match=match):
        wire.decode(wire.encode("ctl", "s", 0, 0, body))


def test_a_device_without_a_hand_force_sends_nil_and_it_reads_nan():
    frame = wire.encode("dst", "s", 0, 0, DeviceState(0.0, 0.1, math.nan, -1))
    assert msgpack.unpackb(frame[:-4])[8] is None
    assert math.isnan(wire.decode(frame, session="s", kind="dst").body.f_h_N)
