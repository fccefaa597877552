"""tdpc_net/runtime/transport.py: the ports a launcher hands its children."""

from __future__ import annotations

import socket

from tdpc_net.runtime import transport


def test_free_ports_are_distinct_bindable_and_outside_the_kernel_s_own_range():
    lo, hi = transport.ephemeral_range()
    for _ in range(20):
        ports = transport.free_ports(3)
        assert len(set(ports)) == 3
        assert all(transport.LOWEST_FREE_PORT <= p < lo or hi < p <= 65535 for p in ports), (ports, lo, hi)
        socks = [socket.create_server(("127.0.0.1", p)) for p in ports]     # each is free to bind
        for s in socks:
            s.close()


def test_a_port_the_kernel_hands_out_itself_is_never_one_of_them():
    # a listener on port 0 (as the launcher's session is) gets a port from the ephemeral range
    held = [socket.create_server(("127.0.0.1", 0)) for _ in range(50)]
    try:
        kernel_s = {s.getsockname()[1] for s in held}
        lo, hi = transport.ephemeral_range()
        assert all(lo <= p <= hi for p in kernel_s)
        assert not kernel_s & {p for _ in range(50) for p in transport.free_ports(3)}
    finally:
        for s in held:
            s.close()


def test_the_ephemeral_range_is_read_from_the_kernel_s_file_with_linux_s_default_otherwise(tmp_path):
    f = tmp_path / "ip_local_port_range"
    f.write_text("40000\t50000\n")
    assert transport.ephemeral_range(f) == (40000, 50000)
    f.write_text("garbage\n")
    assert transport.ephemeral_range(f) == (32768, 60999)
    assert transport.ephemeral_range(tmp_path / "missing") == (32768, 60999)


def test_a_session_opens_without_waiting_for_peers_unless_its_file_says_how_long(tmp_path):
    import json
    # Zenoh's own default makes every peer's open wait 500 ms for peers to appear
    conf = transport.session_config(file=None, mode="peer", listen=None, connect=[], connect_timeout_ms=-1)
    assert json.loads(conf.get_json("scouting/delay")) == 0
    file = tmp_path / "zenoh.json5"
    file.write_text("{ scouting: { delay: 250 } }")
    conf = transport.session_config(file=file, mode="peer", listen=None, connect=[], connect_timeout_ms=-1)
    assert json.loads(conf.get_json("scouting/delay")) == 250
