#!/usr/bin/env python3
"""rtarm-sim mastered by an independent CANopen stack (the Python `canopen`
package over `python-can` SocketCAN): interoperability measured against a
stack rtarm did not write.

Expects a running simulator (scripts/interop-test starts it in the vcan
guest): the palletizer's three drives, nodes 1,2,3 on vcan0 by default:

    rtarm-sim --iface vcan0 --arm config/arms/palletizer.toml --period 10

Every drive is a `canopen.BaseNode402` (a `RemoteNode`) loaded from
docs/rtarm-sim.eds. The checks run in order, each prints one line; the
first failure stops the run with exit status 1:

  NMT: reset communication -> boot-up; heartbeat from 0x1017 seen as
    pre-operational, then operational after NMT start (parsed by the package).
  SDO upload of 0x1000, 0x1018 (identity) and 0x6502 against the EDS.
  SDO download + upload round trips (u16 0x6072, i32 0x607A); abort codes
    for an unknown object (0x06020000), an unknown sub-index, a read-only
    object, raised as canopen.SdoAbortedError.
  PDO remapping by the package's pdo API: TPDO1 = 0x6041 + 0x6064,
    transmission type 1, RPDO1 = 0x6071; mapping read back by SDO; no TPDO
    in pre-operational; one TPDO per node per SYNC when operational.
  CiA 402: the package's state machine (BaseNode402.state) enables node 1
    in CST (mode 10); a torque target by RPDO1 moves the joint over SYNCs
    in the torque's direction (both signs) while braked nodes 2, 3 hold.

Guest timing is emulated: timeouts are generous, only counts and orderings
are asserted. Environment: RTARM_INTEROP_IFACE (vcan0), RTARM_INTEROP_NODES
(1,2,3; the first node is driven, at least 2 nodes).
"""

import os
import sys
import threading
import time
import traceback

import logging

import canopen
from canopen.profiles.p402 import BaseNode402, State402

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
EDS = os.path.join(ROOT, "docs", "rtarm-sim.eds")
IFACE = os.environ.get("RTARM_INTEROP_IFACE", "vcan0")
NODES = [int(n) for n in os.environ.get("RTARM_INTEROP_NODES", "1,2,3").split(",")]
TIMEOUT = 10.0  # seconds for anything the guest has to do
HEARTBEAT_MS = 50
TORQUE = 300  # per-mille of 0x6076 rated torque (palletizer waist: 3 N·m)

# NMT states as in heartbeats (CiA 301 7.2.8.3.2.1)
BOOT_UP, STOPPED, OPERATIONAL, PRE_OPERATIONAL = 0x00, 0x04, 0x05, 0x7F


def wait_until(what, pred, timeout=TIMEOUT):
    """Poll pred() until true; AssertionError naming `what` on timeout."""
    end = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > end:
            raise AssertionError(f"timeout ({timeout} s) waiting for {what}")
        time.sleep(0.005)


class Recorder:
    """Thread-safe per-node lists of heartbeat states and TPDO1 values."""

    def __init__(self):
        self.lock = threading.Lock()
        self.heartbeats = {n: [] for n in NODES}
        self.tpdo1 = {n: [] for n in NODES}  # (statusword, position)

    def heartbeat(self, node_id):
        def cb(state):
            with self.lock:
                self.heartbeats[node_id].append(state)

        return cb

    def tpdo(self, node_id):
        def cb(pdo_map):
            with self.lock:
                self.tpdo1[node_id].append(
                    (pdo_map[0x6041].raw, pdo_map[0x6064].raw)
                )

        return cb

    def hb(self, n):
        with self.lock:
            return list(self.heartbeats[n])

    def pdos(self, n):
        with self.lock:
            return list(self.tpdo1[n])

    def count(self, n):
        with self.lock:
            return len(self.tpdo1[n])


class Interop:
    def __init__(self):
        self.network = canopen.Network()
        self.network.connect(interface="socketcan", channel=IFACE)
        self.rec = Recorder()
        self.nodes = {}
        for n in NODES:
            node = BaseNode402(n, EDS)
            assert isinstance(node, canopen.RemoteNode)
            node.sdo.RESPONSE_TIMEOUT = 2.0
            node.TIMEOUT_CHECK_TPDO = TIMEOUT
            node.TIMEOUT_SWITCH_STATE_SINGLE = TIMEOUT
            node.TIMEOUT_SWITCH_STATE_FINAL = 3 * TIMEOUT
            node.TIMEOUT_SWITCH_OP_MODE = TIMEOUT
            self.network.add_node(node)
            node.nmt.add_heartbeat_callback(self.rec.heartbeat(n))
            self.nodes[n] = node
        self.driven = NODES[0]
        self.braked = NODES[1:]

    def syncs(self, k):
        """Send k SYNCs one by one, each after every node's TPDO1 of the
        previous one arrived (the simulator steps once per SYNC)."""
        for _ in range(k):
            before = {n: self.rec.count(n) for n in NODES}
            self.network.sync.transmit()
            wait_until(
                "one TPDO1 per node after SYNC",
                lambda: all(self.rec.count(n) > before[n] for n in NODES),
            )

    # ---- NMT -------------------------------------------------------------

    def nmt_boot_up(self):
        # Broadcast (node 0); repeated in case the simulator was not yet
        # listening when the test started.
        for attempt in range(5):
            self.network.nmt.state = "RESET COMMUNICATION"
            try:
                wait_until(
                    "boot-up (0x700+id, 0x00) from every node",
                    lambda: all(BOOT_UP in self.rec.hb(n) for n in NODES),
                    timeout=3.0,
                )
                break
            except AssertionError:
                if attempt == 4:
                    raise
        for n, node in self.nodes.items():
            assert node.nmt.state == "PRE-OPERATIONAL", (
                f"node {n}: package NMT state after boot-up {node.nmt.state!r}"
            )
        return f"boot-up from nodes {NODES} after NMT reset communication"

    def nmt_heartbeat_preop(self):
        for n, node in self.nodes.items():
            node.sdo[0x1017].raw = HEARTBEAT_MS
        for n in NODES:
            wait_until(
                f"pre-operational heartbeat of node {n}",
                lambda: self.rec.hb(n)[-3:] == [PRE_OPERATIONAL] * 3,
            )
            assert self.nodes[n].sdo[0x1017].raw == HEARTBEAT_MS
        return f"0x1017 = {HEARTBEAT_MS} ms: heartbeats 0x7F from every node"

    def nmt_stopped_no_sdo(self):
        n = self.braked[-1]
        node = self.nodes[n]
        node.nmt.state = "STOPPED"
        wait_until(
            f"stopped heartbeat of node {n}",
            lambda: self.rec.hb(n)[-1:] == [STOPPED],
        )
        node.sdo.RESPONSE_TIMEOUT = 0.5
        try:
            node.sdo.upload(0x1000, 0)
        except canopen.SdoCommunicationError as e:
            answered = e
        else:
            answered = None
        finally:
            node.sdo.RESPONSE_TIMEOUT = 2.0
        assert answered is not None and not isinstance(
            answered, canopen.SdoAbortedError
        ), f"node {n} in STOPPED answered an SDO (CiA 301: no SDO in stopped): {answered!r}"
        node.nmt.state = "PRE-OPERATIONAL"
        wait_until(
            f"pre-operational heartbeat of node {n} again",
            lambda: self.rec.hb(n)[-1:] == [PRE_OPERATIONAL],
        )
        return f"node {n}: stopped (0x04) -> no SDO answer -> pre-operational (0x7F)"

    def nmt_operational(self):
        self.network.nmt.state = "OPERATIONAL"  # broadcast start
        for n, node in self.nodes.items():
            wait_until(
                f"operational heartbeat of node {n}",
                lambda: self.rec.hb(n)[-2:] == [OPERATIONAL] * 2,
            )
            node.nmt.wait_for_heartbeat(TIMEOUT)
            assert node.nmt.state == "OPERATIONAL", (
                f"node {n}: package NMT state {node.nmt.state!r}"
            )
            seq = self.rec.hb(n)
            first = {s: seq.index(s) for s in (BOOT_UP, PRE_OPERATIONAL, OPERATIONAL)}
            assert first[BOOT_UP] < first[PRE_OPERATIONAL] < first[OPERATIONAL], (
                f"node {n}: heartbeat order {seq}"
            )
        return "boot-up -> pre-operational -> operational in every node's heartbeats"

    # ---- SDO -------------------------------------------------------------

    def sdo_device_type(self):
        for n, node in self.nodes.items():
            v = node.sdo[0x1000].raw
            assert v & 0xFFFF == 402, f"node {n}: 0x1000 = {v:#010x}, profile != 402"
            assert v == node.sdo[0x1000].od.default, (
                f"node {n}: 0x1000 = {v:#010x}, EDS {node.sdo[0x1000].od.default:#010x}"
            )
        return f"0x1000 = {v:#010x} (CiA 402) on every node, as in the EDS"

    def sdo_identity(self):
        for n, node in self.nodes.items():
            ident = node.sdo[0x1018]
            sub0 = ident[0].raw
            assert sub0 >= 4, f"node {n}: 0x1018 sub0 = {sub0}"
            for sub in (1, 2, 3):
                v, d = ident[sub].raw, ident[sub].od.default
                assert v == d, f"node {n}: 0x1018 sub{sub} = {v:#x}, EDS {d:#x}"
            serial = ident[4].raw
            assert serial == n, f"node {n}: serial 0x1018 sub4 = {serial}"
        return (
            f"0x1018: {sub0} subs, product {ident[2].raw:#010x}, "
            f"revision {ident[3].raw:#010x}, serial = node id"
        )

    def sdo_drive_modes(self):
        for n, node in self.nodes.items():
            v = node.sdo[0x6502].raw
            for mode in (
                "CYCLIC SYNCHRONOUS TORQUE",
                "CYCLIC SYNCHRONOUS VELOCITY",
                "CYCLIC SYNCHRONOUS POSITION",
            ):
                assert node.is_op_mode_supported(mode), (
                    f"node {n}: 0x6502 = {v:#x} lacks {mode}"
                )
            assert not node.is_op_mode_supported("HOMING"), f"node {n}: {v:#x}"
        return f"0x6502 = {v:#010x}: CSP, CSV, CST supported, homing not"

    def sdo_round_trip(self):
        for n, node in self.nodes.items():
            mt = node.sdo[0x6072]
            old = mt.raw
            new = old - 123 if old > 123 else old + 123
            mt.raw = new
            back = mt.raw
            mt.raw = old
            assert back == new, f"node {n}: wrote 0x6072 = {new}, read {back}"
            assert mt.raw == old, f"node {n}: 0x6072 not restored"
            tp = node.sdo[0x607A]
            tp.raw = -123456
            back = tp.raw
            tp.raw = 0
            assert back == -123456, f"node {n}: wrote 0x607A = -123456, read {back}"
        return "0x6072 (u16) and 0x607A (i32, negative) written and read back"

    def expect_abort(self, node, code, op, what):
        try:
            op()
        except canopen.SdoAbortedError as e:
            assert e.code == code, f"{what}: abort {e.code:#010x}, expected {code:#010x}"
            return
        raise AssertionError(f"{what}: no SDO abort (expected {code:#010x})")

    def sdo_aborts(self):
        for n, node in self.nodes.items():
            self.expect_abort(
                node, 0x06020000, lambda: node.sdo.upload(0x2345, 0),
                f"node {n}: upload 0x2345 (unknown object)",
            )
            self.expect_abort(
                node, 0x06090011, lambda: node.sdo.upload(0x1018, 9),
                f"node {n}: upload 0x1018 sub9 (unknown sub-index)",
            )
            self.expect_abort(
                node, 0x06010002,
                lambda: node.sdo.download(0x6041, 0, b"\x00\x00"),
                f"node {n}: download 0x6041 (read-only)",
            )
        return "SdoAbortedError 0x06020000 / 0x06090011 / 0x06010002 as CiA 301 says"

    # ---- PDO -------------------------------------------------------------

    def pdo_remap(self):
        for n, node in self.nodes.items():
            node.tpdo.read()
            t = node.tpdo[1]
            t.clear()
            t.add_variable(0x6041)
            t.add_variable(0x6064)
            t.trans_type = 1
            t.enabled = True
            t.save()
            t.add_callback(self.rec.tpdo(n))
            node.rpdo.read()
            r = node.rpdo[1]
            r.clear()
            r.add_variable(0x6071)
            r.trans_type = 1
            r.enabled = True
            r.save()
            # Read back through SDO, independent of the package's pdo cache.
            m = [node.sdo[0x1A00][s].raw for s in (0, 1, 2)]
            assert m == [2, 0x60410010, 0x60640020], f"node {n}: 0x1A00 = {m}"
            cob = node.sdo[0x1800][1].raw
            assert cob & 0x7FF == 0x180 + n and not cob & 0x80000000, (
                f"node {n}: 0x1800 sub1 = {cob:#x}"
            )
            assert node.sdo[0x1800][2].raw == 1
            m = [node.sdo[0x1600][s].raw for s in (0, 1)]
            assert m == [1, 0x60710010], f"node {n}: 0x1600 = {m}"
            assert node.sdo[0x1400][1].raw & 0x800007FF == 0x200 + n
            # The package's own re-read sees the same mapping.
            fresh = BaseNode402(n, EDS)
            fresh.associate_network(self.network)
            fresh.sdo.RESPONSE_TIMEOUT = 2.0
            fresh.tpdo.read()
            names = [(v.index, v.subindex, v.length) for v in fresh.tpdo[1]]
            fresh.remove_network()
            assert names == [(0x6041, 0, 16), (0x6064, 0, 32)], f"node {n}: {names}"
        return "TPDO1 = 0x6041:16 + 0x6064:32 type 1, RPDO1 = 0x6071:16, read back"

    def pdo_none_preop(self):
        for _ in range(5):
            self.network.sync.transmit()
            time.sleep(0.05)
        time.sleep(1.0)
        counts = {n: self.rec.count(n) for n in NODES}
        assert all(c == 0 for c in counts.values()), (
            f"TPDOs in pre-operational (CiA 301: PDOs only when operational): {counts}"
        )
        return "5 SYNCs in pre-operational: no TPDO"

    def pdo_per_sync(self):
        k = 20
        before = {n: self.rec.count(n) for n in NODES}
        self.syncs(k)
        time.sleep(0.5)
        got = {n: self.rec.count(n) - before[n] for n in NODES}
        assert all(g == k for g in got.values()), f"{k} SYNCs -> TPDO1s {got}"
        for n, node in self.nodes.items():
            sw, pos = self.rec.pdos(n)[-1]
            assert (sw, pos) == (node.sdo[0x6041].raw, node.sdo[0x6064].raw), (
                f"node {n}: TPDO ({sw:#06x}, {pos}) != SDO"
            )
            assert sw & 0x4F == 0x40, f"node {n}: statusword {sw:#06x}, not switch on disabled"
        return f"{k} SYNCs -> exactly {k} TPDO1s per node; values = SDO uploads"

    # ---- CiA 402 ---------------------------------------------------------

    def cia402_enable(self):
        n = self.driven
        node = self.nodes[n]
        want = ["SWITCH ON DISABLED", "READY TO SWITCH ON", "SWITCHED ON", "OPERATION ENABLED"]
        self.network.sync.start(0.01)
        try:
            node.setup_402_state_machine(read_pdos=False)
            node.check_statusword(TIMEOUT)
            assert node.state == "SWITCH ON DISABLED", f"node {n}: {node.state}"
            node.op_mode = "CYCLIC SYNCHRONOUS TORQUE"
            shown = node.sdo[0x6061].raw
            assert shown == 10, f"node {n}: 0x6061 = {shown} after 0x6060 = 10"
            start = self.rec.count(n)
            # One transition at a time, each seen in a TPDO before the
            # next: the master's SDO round trips can be quicker than the
            # 10 ms between SYNCs.
            for i, state in enumerate(want):
                if i > 0:
                    node.state = state
                mask, bits = State402.SW_MASK[state]
                wait_until(
                    f"node {n}: a TPDO in {state}",
                    lambda m=mask, b=bits: self.rec.count(n) > start and self.rec.pdos(n)[-1][0] & m == b,
                )
            node.check_statusword(TIMEOUT)
            assert node.state == "OPERATION ENABLED", f"node {n}: {node.state}"
        finally:
            self.network.sync.stop()
        time.sleep(0.2)
        seen = []
        for sw, _ in self.rec.pdos(n)[start:]:
            for state, (mask, bits) in State402.SW_MASK.items():
                if sw & mask == bits:
                    if not seen or seen[-1] != state:
                        seen.append(state)
                    break
        assert seen == want, f"node {n}: statusword states in TPDOs {seen}"
        return f"node {n}: CST (0x6061 = 10), " + " -> ".join(seen)

    def cia402_torque(self):
        n = self.driven
        node = self.nodes[n]
        rp = node.rpdo[1]

        def run(torque, k):
            rp[0x6071].raw = torque
            rp.transmit()
            start = self.rec.count(n)
            self.syncs(k)
            return [p for _, p in self.rec.pdos(n)[start:]]

        braked0 = {b: self.rec.pdos(b)[-1][1] for b in self.braked}
        up = run(TORQUE, 40)
        rise = [b - a for a, b in zip(up, up[1:])]
        assert up[-1] > up[0], f"node {n}: +{TORQUE} torque, position {up[0]} -> {up[-1]}"
        assert all(d >= 0 for d in rise), f"node {n}: +torque, position fell: {up}"
        down = run(-TORQUE, 120)
        fall = [b - a for a, b in zip(down, down[1:])]
        assert all(d < 0 for d in fall[-10:]), (
            f"node {n}: -{TORQUE} torque, position not falling at the end: {down[-11:]}"
        )
        assert down[-1] < max(down), f"node {n}: {down}"
        run(0, 1)
        for b in self.braked:
            sw, pos = self.rec.pdos(b)[-1]
            assert pos == braked0[b], f"braked node {b} moved {braked0[b]} -> {pos}"
            assert sw & 0x6F != 0x27, f"braked node {b} enabled: {sw:#06x}"
        tq = node.sdo[0x6077].raw
        self.network.sync.start(0.01)
        try:
            node.state = "SWITCH ON DISABLED"
            node.check_statusword(TIMEOUT)
            assert node.state == "SWITCH ON DISABLED", f"node {n}: {node.state}"
        finally:
            self.network.sync.stop()
        return (
            f"node {n}: +{TORQUE}\u2030 x40 SYNCs: {up[0]} -> {up[-1]} (rising), "
            f"-{TORQUE}\u2030 x120: peak {max(down)} -> {down[-1]} (falling); "
            f"nodes {self.braked} held; 0x6077 = {tq}; disabled again"
        )

    def close(self):
        try:
            self.network.sync.stop()
        except Exception:
            pass
        self.network.disconnect()


def main():
    # The package's warnings (SDO fallbacks of BaseNode402) are expected.
    # So is the SDO client's "aborted by client" on the timeout in STOPPED.
    logging.basicConfig(level=logging.ERROR)
    logging.getLogger("canopen.sdo.client").setLevel(logging.CRITICAL)
    t = Interop()
    checks = [
        ("nmt boot-up", t.nmt_boot_up),
        ("nmt heartbeat pre-operational", t.nmt_heartbeat_preop),
        ("nmt stopped: no sdo", t.nmt_stopped_no_sdo),
        ("sdo 0x1000 device type", t.sdo_device_type),
        ("sdo 0x1018 identity", t.sdo_identity),
        ("sdo 0x6502 drive modes", t.sdo_drive_modes),
        ("sdo download/upload", t.sdo_round_trip),
        ("sdo aborts", t.sdo_aborts),
        ("pdo remap by the pdo api", t.pdo_remap),
        ("pdo none in pre-operational", t.pdo_none_preop),
        ("nmt operational", t.nmt_operational),
        ("pdo one tpdo per sync", t.pdo_per_sync),
        ("cia402 enable in cst", t.cia402_enable),
        ("cia402 torque moves the joint", t.cia402_torque),
    ]
    started = time.monotonic()
    status = 0
    try:
        for name, fn in checks:
            try:
                detail = fn()
            except Exception as e:  # every failure names its check
                print(f"FAIL {name}: {type(e).__name__}: {e}", flush=True)
                traceback.print_exc()
                status = 1
                break
            print(f"ok   {name}: {detail}", flush=True)
    finally:
        t.close()
    took = time.monotonic() - started
    print(
        f"interop: {'FAILED' if status else 'all checks passed'} "
        f"(canopen {canopen.__version__}, {took:.1f} s)",
        flush=True,
    )
    return status


if __name__ == "__main__":
    sys.exit(main())
