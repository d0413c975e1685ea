#!/usr/bin/env python3
"""CiA 402 servo drives written on another CANopen stack (the Python
`canopen` package as LocalNodes over `python-can` SocketCAN), for rtarmd
to master: interoperability measured against drives rtarm did not write.

    drive_canopen.py --iface vcan0 --nodes 1,2,3 [--inertia J1,J2,J3] ...

One LocalNode per node id on one interface, with its own dictionary built
here (not rtarm-sim's EDS). What each implements, and nothing of rtarm:

  NMT slave: boot-up, pre-operational; start, stop, enter pre-operational,
    reset (boot-up again, dictionary back to its defaults); no SDO in
    stopped, PDOs only in operational.
  SDO server: the package's, on this dictionary; writes checked as
    CiA 301 says (read-only, size, PDO mapping rules below).
  Heartbeat producer 0x1017 (the package's NmtSlave); consumer 0x1016 of
    the master's heartbeat, armed by its first one: when it stops, EMCY
    0x8130 and the reaction 0x6007 (1 fault, 2 disable voltage, 3 quick
    stop) in operation enabled.
  PDOs as the master maps them by SDO: RPDO 0x1400/0x1600, TPDO
    0x1800/0x1A00 (1-4 each). The mapping may change only while the PDO is
    invalid (COB-ID bit 31) and sub 0 is 0; entries must name mappable
    objects of their length, at most 64 bits. Factory mapping: RPDO1 =
    controlword, TPDO1 = statusword (type 255), the rest invalid.
    Transmission types 0-240: RPDO data act at the next SYNC, TPDO every
    n-th SYNC; 254/255: RPDO data act at once, TPDO not sent (no events).
  CiA 402: the power state machine on the controlword 0x6040 (by SDO or
    RPDO), statusword 0x6041 (state bits, voltage enabled, remote); modes
    0x6060/0x6061, CST (10) only (0x6502 bit 9); quick stop option 0x605A
    (1-4: switch on disabled once stopped, 5-8: stay in quick stop).
  Plant per axis, on the motor shaft: J θ̈ = τ − b θ̇ (no gravity), solved
    exactly over the communication cycle period 0x1006 once per SYNC, with
    τ = 0x6071 (‰ of rated torque 0x6076, mN·m) clipped at max torque
    0x6072, in operation enabled; otherwise a brake holds θ. Position
    0x6064 = θ · counts/rev / 2π, velocity 0x606C in counts/s, torque
    0x6077 in ‰. Outside the software position limits 0x607D: fault,
    EMCY 0x8612. Max motor speed 0x6080 is kept, not enforced.

At every SYNC: TPDOs with the state at the SYNC, latched RPDOs act, the
plant steps one period. On SIGTERM/SIGINT every node's final NMT and CiA
402 state is printed (with its SYNC-to-TPDO times), then one JSON line
(`drive_canopen: final {...}`).
"""

import argparse
import json
import math
import signal
import struct
import threading
import time

import can
import canopen
from canopen import objectdictionary as od
from canopen.objectdictionary import datatypes as dt
from canopen.sdo import SdoAbortedError

U8, U16, U32, I8, I16, I32 = (dt.UNSIGNED8, dt.UNSIGNED16, dt.UNSIGNED32,
                              dt.INTEGER8, dt.INTEGER16, dt.INTEGER32)
# CiA 402 states and their statusword bits 0-3, 5, 6
STATUS = {"NotReadyToSwitchOn": 0x00, "SwitchOnDisabled": 0x40, "ReadyToSwitchOn": 0x21,
          "SwitchedOn": 0x23, "OperationEnabled": 0x27, "QuickStopActive": 0x07,
          "FaultReactionActive": 0x0F, "Fault": 0x08}
POWERED = ("ReadyToSwitchOn", "SwitchedOn", "OperationEnabled", "QuickStopActive")
CST = 10
INVALID = 0x80000000
# Aborts (CiA 301 7.2.4.3.17): unsupported access, not mappable, PDO too long, value range
UNSUPPORTED, NOT_MAPPABLE, TOO_LONG, RANGE = 0x06010000, 0x06040041, 0x06040042, 0x06090030
COMM = [*range(0x1400, 0x1404), *range(0x1800, 0x1804)]  # PDO communication, mapping + 0x200


def dictionary(node_id, rated_mnm):
    """The drive's object dictionary (CiA 301 + the CiA 402 objects of CST)."""
    d = od.ObjectDictionary()

    def var(index, sub, name, typ, access, default, pdo=False):
        v = od.ODVariable(name, index, sub)
        v.data_type, v.access_type, v.default, v.pdo_mappable = typ, access, default, pdo
        return v

    def add(index, name, typ, access, default=0, pdo=False):
        d.add_object(var(index, 0, name, typ, access, default, pdo))

    def record(index, name, subs):
        r = od.ODRecord(name, index)
        for sub, (n, typ, access, default) in enumerate(subs):
            r.add_member(var(index, sub, n, typ, access, default))
        d.add_object(r)

    add(0x1000, "Device type", U32, "ro", 0x00020192)  # CiA 402, servo drive
    add(0x1001, "Error register", U8, "ro", 0, pdo=True)
    add(0x1006, "Communication cycle period", U32, "rw")
    record(0x1016, "Consumer heartbeat time", [("count", U8, "ro", 1), ("consumer 1", U32, "rw", 0)])
    add(0x1017, "Producer heartbeat time", U16, "rw")
    record(0x1018, "Identity", [("count", U8, "ro", 4), ("vendor", U32, "ro", 0),
                                ("product", U32, "ro", 0x50594456), ("revision", U32, "ro", 1),
                                ("serial", U32, "ro", node_id)])
    for n in range(4):
        for comm, base, factory, ttype in ((0x1400, 0x200, 0x60400010, 255), (0x1800, 0x180, 0x60410010, 255)):
            cob = base + 0x100 * n + node_id | (0 if n == 0 else INVALID)
            record(comm + n, f"PDO {comm + n:#x} communication",
                   [("count", U8, "ro", 2), ("COB-ID", U32, "rw", cob), ("type", U8, "rw", ttype)])
            entries = [factory if n == 0 else 0] + [0] * 7
            record(comm + 0x200 + n, f"PDO {comm + n:#x} mapping",
                   [("count", U8, "rw", 1 if n == 0 else 0)] + [(f"entry {k}", U32, "rw", e)
                                                               for k, e in enumerate(entries, 1)])
    add(0x603F, "Error code", U16, "ro", 0, pdo=True)
    add(0x6007, "Abort connection option", I16, "rw", 1)
    add(0x6040, "Controlword", U16, "rw", 0, pdo=True)
    add(0x6041, "Statusword", U16, "ro", 0, pdo=True)
    add(0x605A, "Quick stop option", I16, "rw", 2)
    add(0x6060, "Modes of operation", I8, "rw", 0, pdo=True)
    add(0x6061, "Modes of operation display", I8, "ro", 0, pdo=True)
    add(0x6064, "Position actual value", I32, "ro", 0, pdo=True)
    add(0x606C, "Velocity actual value", I32, "ro", 0, pdo=True)
    add(0x6071, "Target torque", I16, "rw", 0, pdo=True)
    add(0x6072, "Max torque", U16, "rw", 1000, pdo=True)
    add(0x6076, "Rated torque", U32, "ro", rated_mnm)
    add(0x6077, "Torque actual value", I16, "ro", 0, pdo=True)
    record(0x607D, "Software position limit", [("count", U8, "ro", 2), ("min", I32, "rw", 0), ("max", I32, "rw", 0)])
    add(0x6080, "Max motor speed", U32, "rw", 0)
    add(0x6502, "Supported drive modes", U32, "ro", 1 << 9)  # CST
    return d


class Drive:
    """One node: dictionary, NMT, PDOs, CiA 402 and the axis' plant."""

    def __init__(self, network, node_id, inertia, viscous, rated_nm, counts_per_rev, period_s, lock):
        self.id, self.J, self.b, self.lock = node_id, inertia, viscous, lock
        self.counts_per_rad = counts_per_rev / (2 * math.pi)
        self.default_period = period_s
        self.node = canopen.LocalNode(node_id, dictionary(node_id, round(rated_nm * 1000)))
        network.add_node(self.node)
        # CiA 301: no SDO in stopped (the package's server would answer)
        network.unsubscribe(0x600 + node_id, self.node.sdo.on_request)
        network.subscribe(0x600 + node_id, self.sdo_request)
        self.node.add_read_callback(self.read)
        self.node.add_write_callback(self.write)
        self.q = self.v = 0.0
        self.first_torque_nm, self.syncs, self.rpdos, self.lost_enabled = None, 0, 0, False
        self.busy = []  # ms from each SYNC's arrival to its TPDOs sent
        self.boot()

    def boot(self):
        """Power-on or NMT reset: defaults, boot-up, pre-operational."""
        self.node.data_store.clear()
        self.maps = {}
        self.state, self.torque, self.last_cw = "SwitchOnDisabled", 0, 0
        self.latched, self.sync_count, self.master_seen, self.lost = {}, {}, None, False
        self.node.nmt.state = "INITIALISING"  # the package sends the boot-up
        self.node.nmt.state = "PRE-OPERATIONAL"  # and starts the heartbeat from 0x1017

    def raw(self, index, sub=0):
        obj = self.node.object_dictionary.get_variable(index, sub)
        return obj.decode_raw(self.node.get_data(index, sub))

    def mapping(self, comm):
        """(COB-ID, type, entries (index, sub, bytes)) of PDO `comm`, None when
        invalid; kept until a write to its objects."""
        if comm not in self.maps:
            cob, m = self.raw(comm, 1), comm + 0x200
            entries = [self.raw(m, k) for k in range(1, self.raw(m, 0) + 1)]
            self.maps[comm] = None if cob & INVALID else (
                cob & 0x7FF, self.raw(comm, 2), [(e >> 16, (e >> 8) & 0xFF, (e & 0xFF) // 8) for e in entries])
        return self.maps[comm]

    def sdo_request(self, can_id, data, timestamp):
        if self.node.nmt.state != "STOPPED":
            with self.lock:
                self.node.sdo.on_request(can_id, data, timestamp)

    # ---- the dictionary's live objects and the checks on writes --------

    def read(self, index, subindex, od):
        if index == 0x6041:
            s = self.state
            return STATUS[s] | (0x10 if s in POWERED else 0) | 0x200  # voltage enabled, remote
        if index == 0x6061:
            return self.raw(0x6060)
        if index in (0x6064, 0x606C):
            return round((self.q if index == 0x6064 else self.v) * self.counts_per_rad)
        return self.torque if index == 0x6077 else None

    def write(self, index, subindex, od, data):
        value = od.decode_raw(data)
        self.maps.pop(index, None)
        self.maps.pop(index - 0x200, None)
        if index == 0x6040:
            self.controlword(value)
        elif index == 0x6060 and value != CST:
            raise SdoAbortedError(RANGE)
        elif index in COMM and subindex == 1:
            old = self.raw(index, 1)
            if value & 0x20000000 or not (old | value) & INVALID and value != old:
                raise SdoAbortedError(RANGE)  # 29-bit id, or a new id while valid
        elif index in COMM and subindex == 2 and 241 <= value <= 253:
            raise SdoAbortedError(RANGE)
        elif index - 0x200 in COMM:
            if not self.raw(index - 0x200, 1) & INVALID or (subindex > 0 and self.raw(index, 0)):
                raise SdoAbortedError(UNSUPPORTED)  # mapping changes: PDO invalid, sub 0 = 0
            if subindex == 0:
                entries = [self.raw(index, k) for k in range(1, min(value, 8) + 1)]
                if value > 8 or sum(e & 0xFF for e in entries) > 64:
                    raise SdoAbortedError(TOO_LONG)
                if 0 in entries:
                    raise SdoAbortedError(NOT_MAPPABLE)
            elif value:
                obj = self.node.object_dictionary.get_variable(value >> 16, (value >> 8) & 0xFF)
                if obj is None or not obj.pdo_mappable or len(obj) != value & 0xFF:
                    raise SdoAbortedError(NOT_MAPPABLE)

    # ---- CiA 402 ---------------------------------------------------------

    def controlword(self, cw):
        s, edge = self.state, cw & 0x80 and not self.last_cw & 0x80
        self.last_cw = cw
        if s == "Fault":
            if edge:
                self.state = "SwitchOnDisabled"  # 15
        elif s == "FaultReactionActive":
            pass
        elif cw & 0x02 == 0:
            self.state = "SwitchOnDisabled"  # disable voltage: 7, 9, 10, 12
        elif cw & 0x04 == 0:  # quick stop: 7, 10, 11
            if s == "OperationEnabled":
                self.state = self.quick_stop()
            elif s != "QuickStopActive":
                self.state = "SwitchOnDisabled"
        elif cw & 0x07 == 0x06 and s in ("SwitchOnDisabled", "SwitchedOn", "OperationEnabled"):
            self.state = "ReadyToSwitchOn"  # shutdown: 2, 6, 8
        elif cw & 0x0F == 0x07 and s in ("ReadyToSwitchOn", "OperationEnabled"):
            self.state = "SwitchedOn"  # switch on 3, disable operation 5
        elif cw & 0x0F == 0x0F and s in ("ReadyToSwitchOn", "SwitchedOn", "QuickStopActive"):
            self.state = "OperationEnabled"  # 3 + 4, 4, 16
        if self.state == "OperationEnabled" and s != "OperationEnabled":
            self.first_torque_nm = None

    def quick_stop(self):
        """The brake stops the axis at once: then 0x605A 1-4 leave quick stop."""
        return "SwitchOnDisabled" if 1 <= self.raw(0x605A) <= 4 else "QuickStopActive"

    def fault(self, code):
        self.state = "Fault"
        self.node.data_store.setdefault(0x603F, {})[0] = struct.pack("<H", code)
        self.node.emcy.send(code, 0x01)

    def master_lost(self):
        """Heartbeat consumer 0x1016 tripped: EMCY 0x8130, reaction 0x6007."""
        self.lost = True
        self.node.emcy.send(0x8130, 0x11)
        if self.state == "OperationEnabled":
            self.lost_enabled = True
            reaction = self.raw(0x6007)
            if reaction == 1:
                self.fault(0x8130)
            elif reaction in (2, 3):
                self.state = "SwitchOnDisabled" if reaction == 2 else self.quick_stop()

    # ---- process data ----------------------------------------------------

    def rpdo(self, can_id, data):
        for comm in range(0x1400, 0x1404):
            m = self.mapping(comm)
            if m and m[0] == can_id and len(data) >= sum(n for _, _, n in m[2]):
                self.rpdos += 1
                if m[1] <= 240:
                    self.latched[comm] = (m[2], bytes(data))  # acts at the next SYNC
                else:
                    self.unpack(m[2], data)

    def unpack(self, entries, data):
        at = 0
        for index, sub, n in entries:
            self.node.set_data(index, sub, data[at:at + n])
            at += n

    def sync(self, network, arrived):
        self.syncs += 1
        for comm in range(0x1800, 0x1804):  # the state at the SYNC
            m = self.mapping(comm)
            if m and m[2] and 1 <= m[1] <= 240:
                k = self.sync_count[comm] = self.sync_count.get(comm, 0) + 1
                if k % m[1] == 0:
                    network.send_message(m[0], b"".join(self.node.get_data(i, s)[:n] for i, s, n in m[2]))
        self.busy.append((time.monotonic() - arrived) * 1e3)
        for entries, data in self.latched.values():
            self.unpack(entries, data)
        self.latched = {}
        self.step(self.raw(0x1006) * 1e-6 or self.default_period)

    def step(self, dt_s):
        """J θ̈ = τ − b θ̇ over dt_s with τ constant (exact); a brake when not enabled."""
        if self.state != "OperationEnabled" or self.raw(0x6061) != CST:
            self.v, self.torque = 0.0, 0
            return
        limit = self.raw(0x6072)
        self.torque = max(-limit, min(limit, self.raw(0x6071)))
        tau = self.torque * self.raw(0x6076) * 1e-6  # ‰ of mN·m → N·m
        if self.first_torque_nm is None:
            self.first_torque_nm = tau
        e, v_end = math.exp(-self.b * dt_s / self.J), tau / self.b
        self.q += v_end * dt_s + (self.v - v_end) * self.J / self.b * (1 - e)
        self.v = v_end + (self.v - v_end) * e
        lo, hi = self.raw(0x607D, 1), self.raw(0x607D, 2)
        if lo < hi and not lo <= self.q * self.counts_per_rad <= hi:
            self.fault(0x8612)

    def summary(self):
        return {"nmt": self.node.nmt.state, "state": self.state, "statusword": self.read(0x6041, 0, None),
                "mode": self.raw(0x6061), "position_rad": self.q, "position_counts": self.raw(0x6064),
                "max_torque_nm": self.raw(0x6072) * self.raw(0x6076) * 1e-6,
                "first_torque_nm": self.first_torque_nm, "syncs": self.syncs, "rpdos": self.rpdos,
                "master_lost": self.lost, "master_lost_enabled": self.lost_enabled,
                "sync_to_tpdo_ms": [round(min(self.busy or [0]), 2), round(sorted(self.busy or [0])[len(self.busy) // 2], 2),
                                    round(max(self.busy or [0]), 2)]}


class Bank(can.Listener):
    """Every frame the package does not route itself: SYNC, RPDOs, NMT
    reset, the master's heartbeat (after the package has seen the frame)."""

    def __init__(self, network, drives, lock):
        self.network, self.drives, self.lock = network, drives, lock

    def on_message_received(self, msg):
        arrived = time.monotonic()
        with self.lock:
            for d in self.drives:
                op = d.node.nmt.state == "OPERATIONAL"
                if msg.arbitration_id == 0x080 and op:
                    d.sync(self.network, arrived)
                elif msg.arbitration_id == 0x000 and d.node.nmt.state == "INITIALISING":
                    d.boot()  # NMT reset node / communication
                elif 0x700 < msg.arbitration_id <= 0x77F and msg.arbitration_id - 0x700 == d.raw(0x1016, 1) >> 16:
                    d.master_seen = time.monotonic()
                elif op and 0x180 < msg.arbitration_id < 0x580:
                    d.rpdo(msg.arbitration_id, msg.data)

    def watch(self):
        """Heartbeat consumers, from the main thread."""
        with self.lock:
            for d in self.drives:
                ms = d.raw(0x1016, 1) & 0xFFFF
                if ms and d.master_seen and not d.lost and time.monotonic() - d.master_seen > ms / 1000:
                    d.master_lost()


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    floats = lambda s: [float(x) for x in s.split(",")]  # noqa: E731
    p.add_argument("--iface", default="vcan0")
    p.add_argument("--nodes", default="1,2,3", type=lambda s: [int(x) for x in s.split(",")])
    p.add_argument("--inertia", type=floats, default=[1.0], help="J per axis, kg·m² (motor side)")
    p.add_argument("--viscous", type=floats, default=[0.2], help="b per axis, N·m·s/rad")
    p.add_argument("--rated-torque", type=floats, default=[10.0], help="0x6076 per axis, N·m")
    p.add_argument("--counts-per-rev", type=float, default=131072.0)
    p.add_argument("--period", type=float, default=10.0, help="ms per SYNC until 0x1006 is set")
    a = p.parse_args()
    per_axis = lambda v, i: v[i] if len(v) > 1 else v[0]  # noqa: E731
    network, lock = canopen.Network(), threading.RLock()
    network.connect(interface="socketcan", channel=a.iface)
    drives = [Drive(network, n, per_axis(a.inertia, i), per_axis(a.viscous, i), per_axis(a.rated_torque, i),
                    a.counts_per_rev, a.period / 1000, lock) for i, n in enumerate(a.nodes)]
    bank = Bank(network, drives, lock)
    network.notifier.add_listener(bank)
    done = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: done.set())
    print(f"drive_canopen: nodes {a.nodes} on {a.iface}: boot-up sent, pre-operational "
          f"(canopen {canopen.__version__})", flush=True)
    while not done.wait(0.01):
        bank.watch()
    with lock:
        final = {d.id: d.summary() for d in drives}
    network.disconnect()
    for n, s in final.items():
        print(f"drive_canopen: node {n}: NMT {s['nmt']}, CiA 402 {s['state']} (statusword "
              f"{s['statusword']:#06x}), mode {s['mode']}, position {s['position_rad']:.6f} rad, "
              f"{s['syncs']} SYNCs, {s['rpdos']} RPDOs, SYNC to TPDOs min/median/max {s['sync_to_tpdo_ms']} ms",
              flush=True)
    print("drive_canopen: final " + json.dumps(final), flush=True)


if __name__ == "__main__":
    main()
