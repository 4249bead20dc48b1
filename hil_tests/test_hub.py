"""`aea hub` against python-can's own socketcand interface (and raw sockets
where a test needs to misbehave on purpose)."""

import socket
import threading
import time

import can
import pytest

pytestmark = pytest.mark.timeout(120)

RECV_TIMEOUT_S = 5.0


# --- helpers -----------------------------------------------------------------


class RawClient:
    """A hand-driven socketcand client: the exact bytes on the wire."""

    def __init__(self, hub, rcvbuf: int | None = None, handshake: bool = True):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        if rcvbuf:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        self.sock.connect((hub.host, hub.port))
        self.sock.settimeout(RECV_TIMEOUT_S)
        self.buf = b""
        if handshake:
            assert self.next() == "< hi >"
            self.sock.sendall(f"< open {hub.channel} >".encode())
            assert self.next() == "< ok >"
            self.sock.sendall(b"< rawmode >")
            assert self.next() == "< ok >"

    def next(self) -> str:
        """The next `< ... >` message."""
        while b">" not in self.buf:
            data = self.sock.recv(65536)
            if not data:
                raise ConnectionError("closed by the hub")
            self.buf += data
        start = self.buf.index(b"<")
        end = self.buf.index(b">")
        msg, self.buf = self.buf[start : end + 1], self.buf[end + 1 :]
        return msg.decode()

    def reply(self) -> str:
        """The next message that is not a frame."""
        msg = self.next()
        while msg.startswith("< frame "):
            msg = self.next()
        return msg

    def send(self, text: str):
        self.sock.sendall(text.encode())

    def close(self):
        self.sock.close()


def parse_stats(hub) -> tuple[dict, list[dict]]:
    """Asks the hub with `< stats >`; the summary and one dict per client."""
    c = RawClient(hub)
    c.send("< stats >")
    summary = kv(c.next())
    clients = [kv(c.next()) for _ in range(int(summary["clients"]))]
    c.close()
    return summary, clients


def kv(msg: str) -> dict:
    assert msg.startswith("< stats "), msg
    return dict(w.split("=", 1) for w in msg[1:-1].split() if "=" in w)


def recv_n(bus, n: int, timeout: float = RECV_TIMEOUT_S) -> list[can.Message]:
    out = []
    while len(out) < n:
        m = bus.recv(timeout)
        assert m is not None, f"got {len(out)} of {n} frames"
        out.append(m)
    return out


def settle(sender, *receivers):
    """Until every receiver sees the sender's probes (the hub holds frames for
    a new client during a short handshake grace), then drain everyone."""
    probe = can.Message(arbitration_id=0x1FFFFFF0, is_extended_id=True, data=[0xA5])
    for r in receivers:
        deadline = time.monotonic() + RECV_TIMEOUT_S
        while True:
            sender.send(probe)
            if r.recv(0.1) is not None:
                break
            assert time.monotonic() < deadline, "receiver never saw the probe"
    for b in (sender, *receivers):
        while b.recv(0.15) is not None:
            pass


def key(m: can.Message):
    return (m.arbitration_id, m.is_extended_id, bytes(m.data))


# --- tests -------------------------------------------------------------------


def test_handshake_is_socketcands_byte_for_byte(start_hub):
    hub = start_hub()
    c = RawClient(hub, handshake=False)
    assert c.sock.recv(256) == b"< hi >"
    c.send("< open vcan0 >")
    assert c.sock.recv(256) == b"< ok >"
    c.send("< rawmode >")
    assert c.sock.recv(256) == b"< ok >"
    c.send("< echo >")
    assert c.next() == "< echo >"
    other = hub.bus()
    settle(other, hub.bus())  # harmless; makes sure frames flow
    other.send(can.Message(arbitration_id=0x123, is_extended_id=False, data=[0xDE, 0xAD, 0xBE, 0xEF]))
    frame = c.next()
    while not frame.startswith("< frame 123 "):  # skip the settle probes
        frame = c.next()
    _, _, ident, ts, data, _ = frame.split(" ")
    assert ident == "123" and data == "DEADBEEF"
    sec, usec = ts.split(".")
    assert len(usec) == 6 and abs(int(sec) - time.time()) < 60


def test_frames_reach_all_others_in_order_std_and_ext_dlc_0_to_8(start_hub):
    hub = start_hub()
    sender, *receivers = [hub.bus() for _ in range(4)]
    settle(sender, *receivers)
    sent = []
    for i in range(300):
        ext = i % 2 == 1
        ident = (0x1ABCDE00 + i) if ext else (0x700 - i)
        dlc = i % 9
        data = bytes((i + k) & 0xFF for k in range(dlc))
        sent.append(can.Message(arbitration_id=ident, is_extended_id=ext, data=data))
    edges = [(0x000, False), (0x7FF, False), (0x00000000, True), (0x1FFFFFFF, True)]
    for ident, ext in edges:
        for dlc in range(9):
            sent.append(can.Message(arbitration_id=ident, is_extended_id=ext, data=bytes(range(0xF8, 0xF8 + dlc))))
    for m in sent:
        sender.send(m)
    for r in receivers:
        got = recv_n(r, len(sent))
        assert [key(m) for m in got] == [key(m) for m in sent]
        assert all(m.dlc == len(m.data) for m in got)
        stamps = [m.timestamp for m in got]
        assert stamps == sorted(stamps), "bus timestamps go forward"
    assert sender.recv(0.3) is None, "the sender must not get its own frames back"
    for b in (sender, *receivers):
        b.shutdown()


def test_two_senders_one_global_order(start_hub):
    hub = start_hub()
    a, b, c, d = [hub.bus() for _ in range(4)]
    settle(a, b, c, d)
    settle(b, a, c, d)
    n = 400

    def blast(bus, base):
        for i in range(n):
            bus.send(can.Message(arbitration_id=base, is_extended_id=False, data=i.to_bytes(2, "little")))

    ta = threading.Thread(target=blast, args=(a, 0x100))
    tb = threading.Thread(target=blast, args=(b, 0x200))
    ta.start(), tb.start()
    got_c = recv_n(c, 2 * n)
    got_d = recv_n(d, 2 * n)
    ta.join(), tb.join()
    assert [key(m) for m in got_c] == [key(m) for m in got_d], "one global order for all receivers"
    for base in (0x100, 0x200):
        seq = [int.from_bytes(m.data, "little") for m in got_c if m.arbitration_id == base]
        assert seq == list(range(n)), "each sender's frames in its order"
    at_a = recv_n(a, n)
    assert all(m.arbitration_id == 0x200 for m in at_a)
    for x in (a, b, c, d):
        x.shutdown()


def test_client_disconnecting_mid_stream_harms_nobody(start_hub):
    hub = start_hub()
    sender, receiver = hub.bus(), hub.bus()
    settle(sender, receiver)
    quitter = RawClient(hub)
    half = RawClient(hub)
    for i in range(200):
        sender.send(can.Message(arbitration_id=0x10, is_extended_id=False, data=[i]))
        if i == 100:
            quitter.close()  # gone with frames still queued for it
            half.send("< send 123 2 1")  # half a command, then gone
            half.close()
    got = recv_n(receiver, 200)
    assert [m.data[0] for m in got] == list(range(200))
    late = hub.bus()
    settle(sender, late)
    sender.send(can.Message(arbitration_id=0x11, is_extended_id=False, data=[7]))
    assert recv_n(late, 1)[0].arbitration_id == 0x11
    summary, clients = parse_stats(hub)
    assert sum(1 for c in clients if c["mode"] == "closed") >= 2
    sender.shutdown(), receiver.shutdown(), late.shutdown()


def test_malformed_lines_get_an_error_and_the_client_stays(start_hub):
    hub = start_hub()
    bus = hub.bus()
    c = RawClient(hub)
    settle(bus, hub.bus())
    for bad in ["< send 123 9 1 2 3 4 5 6 7 8 9 >", "< send 800 0 >", "< send 123 2 1 >", "< send xyz 0 >", "< frobnicate >"]:
        c.send(bad)
        reply = c.reply()
        assert reply.startswith("< error "), (bad, reply)
    c.send("junk outside brackets")
    assert c.reply().startswith("< error ")
    c.send("< send 1AAAAAAA 2 1 F1 >")
    m = bus.recv(RECV_TIMEOUT_S)
    assert m is not None and m.arbitration_id == 0x1AAAAAAA and m.is_extended_id and bytes(m.data) == b"\x01\xf1"
    bus.send(can.Message(arbitration_id=0x55, is_extended_id=False, data=[5]))
    while True:
        msg = c.next()
        if msg.startswith("< frame 055 "):
            break
    _, clients = parse_stats(hub)
    assert max(int(x["errors"]) for x in clients) >= 6
    bus.shutdown()


def test_overlong_message_and_garbage_flood_are_cut_off_alone(start_hub):
    hub = start_hub()
    a, b = hub.bus(), hub.bus()
    settle(a, b)
    long_one = RawClient(hub)
    flood = RawClient(hub)
    try:
        long_one.send("< send " + "1" * 1_000_000)
    except (BrokenPipeError, ConnectionResetError):
        pass
    try:
        flood.send("x" * 1_000_000)
    except (BrokenPipeError, ConnectionResetError):
        pass
    for victim in (long_one, flood):
        with pytest.raises((ConnectionError, OSError)):
            while True:
                victim.next()
    a.send(can.Message(arbitration_id=0x77, is_extended_id=False, data=[1]))
    assert recv_n(b, 1)[0].arbitration_id == 0x77
    _, clients = parse_stats(hub)
    assert sum(int(c["cut_off"]) for c in clients) == 2
    a.shutdown(), b.shutdown()


def test_stuck_client_does_not_stall_the_bus(start_hub):
    hub = start_hub("--client-queue", "2048")
    sender = hub.bus()
    receivers = [hub.bus() for _ in range(2)]
    settle(sender, *receivers)
    stuck = RawClient(hub, rcvbuf=4096)  # handshakes, then never reads again
    time.sleep(0.2)  # past its handshake grace: frames now queue for it
    total, window = 20_000, 1000
    got = [[] for _ in receivers]

    def drain(i, r):
        while len(got[i]) < total:
            m = r.recv(RECV_TIMEOUT_S)
            assert m is not None
            got[i].append(int.from_bytes(m.data, "little"))

    threads = [threading.Thread(target=drain, args=(i, r)) for i, r in enumerate(receivers)]
    for t in threads:
        t.start()
    t0 = time.monotonic()
    for w in range(0, total, window):
        for i in range(w, w + window):
            sender.send(can.Message(arbitration_id=0x100 + (i % 16), is_extended_id=False, data=i.to_bytes(4, "little")))
        # Lock-step per window so that python-can's slow receive never overflows
        # an active reader's queue (what is measured here is the stuck one).
        while any(len(g) < w + window for g in got) and time.monotonic() - t0 < 60:
            time.sleep(0.001)
    for t in threads:
        t.join(timeout=60)
    for g in got:
        assert g == list(range(total)), "active receivers lose nothing"
    summary, clients = parse_stats(hub)
    stuck_stats = [c for c in clients if c["mode"] == "raw" and int(c["drops"]) > 0]
    assert len(stuck_stats) == 1, clients
    assert int(stuck_stats[0]["frames_to"]) < total
    assert int(summary["drops"]) == int(stuck_stats[0]["drops"])
    final = hub.stop()
    assert "final stats" in final and "drops" in final
    stuck.close()


def test_bcm_mode_subscribe_cyclic_and_unsupported_commands(start_hub):
    hub = start_hub()
    bus = hub.bus()
    c = RawClient(hub, handshake=False)
    assert c.next() == "< hi >"
    c.send("< open vcan0 >")
    assert c.next() == "< ok >"
    c.send("< subscribe 0 0 123 >")
    c.send("< filter 0 0 123 1 FF >")
    assert c.next().startswith("< error ")
    c.send("< echo >")
    assert c.next() == "< echo >"  # subscription is in place (commands are in order)
    bus.send(can.Message(arbitration_id=0x124, is_extended_id=False, data=[1]))
    bus.send(can.Message(arbitration_id=0x123, is_extended_id=False, data=[0xAB, 0x01]))
    msg = c.next()
    assert msg.startswith("< frame 123 ") and msg.endswith(" AB 01  >"), msg  # BCM-mode layout, 0x124 filtered out
    c.send("< add 0 20000 321 2 aa bb >")
    got = [bus.recv(RECV_TIMEOUT_S) for _ in range(3)]
    assert all(m is not None and m.arbitration_id == 0x321 and bytes(m.data) == b"\xaa\xbb" for m in got)
    c.send("< update 321 1 cc >")
    c.send("< echo >")
    deadline = time.monotonic() + RECV_TIMEOUT_S
    while True:
        m = bus.recv(RECV_TIMEOUT_S)
        assert m is not None
        if bytes(m.data) == b"\xcc":
            break
        assert time.monotonic() < deadline
    c.send("< delete 321 >")
    time.sleep(0.1)
    while bus.recv(0.1) is not None:
        pass
    assert bus.recv(0.2) is None, "deleted job stopped"
    c.send("< rawmode >")
    while c.next() != "< ok >":
        pass
    bus.shutdown()


def test_bitrate_physics_spaces_frames_by_their_wire_time(start_hub):
    bitrate = 125_000
    hub = start_hub("--bitrate", str(bitrate))
    a, b = hub.bus(), hub.bus()
    settle(a, b)
    n = 100
    for i in range(n):
        a.send(can.Message(arbitration_id=0x200, is_extended_id=False, data=bytes([i] * 8)))
    got = recv_n(b, n)
    gaps = [y.timestamp - x.timestamp for x, y in zip(got, got[1:])]
    wire_s = 135 / bitrate  # standard id, 8 bytes, worst-case stuffing, with IFS
    # Back-to-back frames chain on the bus time line: each gap is at least one frame time.
    assert min(gaps) >= wire_s - 2e-6, (min(gaps), wire_s)
    summary, _ = parse_stats(hub)
    assert summary["bitrate"] == str(bitrate)
    assert float(summary["bus_load_pct"]) > 0
    assert float(summary["bus_load_peak_pct"]) >= float(summary["bus_load_pct"])
    assert float(summary["queue_delay_max_us"]) > wire_s * 1e6, "a burst queues for the bus"
    a.shutdown(), b.shutdown()


def test_arbitration_lowest_id_wins_among_pending(start_hub):
    hub = start_hub("--bitrate", "10000")  # 13.5 ms per 8-byte frame: time to queue behind it
    nodes = [hub.bus() for _ in range(3)]
    rx = hub.bus()
    settle(nodes[0], rx, nodes[1], nodes[2])
    settle(nodes[1], rx, nodes[0], nodes[2])
    settle(nodes[2], rx, nodes[0], nodes[1])
    nodes[0].send(can.Message(arbitration_id=0x700, is_extended_id=False, data=[0] * 8))
    time.sleep(0.004)  # on the wire first; the two below arrive during its 13.5 ms
    nodes[1].send(can.Message(arbitration_id=0x300, is_extended_id=False, data=[1]))
    nodes[2].send(can.Message(arbitration_id=0x100, is_extended_id=False, data=[2]))
    got = [m.arbitration_id for m in recv_n(rx, 3)]
    assert got == [0x700, 0x100, 0x300]
    for x in (*nodes, rx):
        x.shutdown()


def echo_exchange(can_echo_bin, url: str, open_bus, reply_timeout: float = RECV_TIMEOUT_S):
    """python-can (through `open_bus`) against our Rust backend at `url`:
    the `can_echo` example answers every frame with id + 1 and inverted data."""
    import subprocess

    frames = []
    for ident, ext in [(0x000, False), (0x123, False), (0x7FE, False), (0x0, True), (0x1ABCDEF0, True), (0x1FFFFFFE, True)]:
        for dlc in range(9):
            frames.append(can.Message(arbitration_id=ident, is_extended_id=ext, data=bytes(range(0x10 * dlc, 0x10 * dlc + dlc))))
    proc = subprocess.Popen([str(can_echo_bin), url, str(len(frames)), "60"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    bus = open_bus()
    try:
        line = proc.stdout.readline()
        assert line.startswith("can_echo: ready"), (line, proc.stderr.read() if proc.poll() is not None else "")
        for m in frames:
            bus.send(m)
            r = bus.recv(reply_timeout)
            while r is not None and r.arbitration_id == 0x1FFFFFF0:
                r = bus.recv(reply_timeout)
            assert r is not None, f"no reply to {m}"
            assert r.arbitration_id == m.arbitration_id + 1 and r.is_extended_id == m.is_extended_id, (m, r)
            assert bytes(r.data) == bytes(b ^ 0xFF for b in m.data), (m, r)
        out, err = proc.communicate(timeout=30)
        assert proc.returncode == 0, err
        assert f"echoed {len(frames)}" in out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        bus.shutdown()


def test_python_can_exchanges_with_our_socketcand_backend(start_hub, can_echo_bin):
    hub = start_hub()
    echo_exchange(can_echo_bin, hub.url, hub.bus)


def test_handshake_survives_a_busy_bus(start_hub):
    """python-can reads each handshake reply with one recv(256) and compares it
    exactly: frames must not ride along with the `< ok >` of rawmode."""
    hub = start_hub()
    blaster = RawClient(hub)
    stop = threading.Event()

    def blast():
        while not stop.is_set():
            blaster.send("< send 123 8 1 2 3 4 5 6 7 8 >" * 50)

    t = threading.Thread(target=blast)
    t.start()
    try:
        for _ in range(10):
            bus = hub.bus()  # raises CanError if "< ok >" came with a frame glued to it
            assert bus.recv(RECV_TIMEOUT_S) is not None
            bus.shutdown()
    finally:
        stop.set()
        t.join()


def test_bad_arguments_exit_2_with_one_line(aea_bin):
    import subprocess

    for args in (["--bitrate", "0"], ["--client-queue", "0"], ["--listen", "not-an-address"]):
        r = subprocess.run([str(aea_bin), "hub", *args], capture_output=True, text=True, timeout=30)
        assert r.returncode == 2, (args, r)
        assert r.stdout == ""
        if args[0] != "--listen":  # (clap's own usage errors carry a hint line)
            assert len(r.stderr.strip().splitlines()) == 1, r.stderr
