#!/usr/bin/env python3
"""The CANopen self-test's two nodes (tests/hil/README.md, "The CANopen self-test"),
run on $HIL_IFACE with hilpy by selftest_canopen.sh, each in a process of its own:

  selftest_canopen.py device EDS OUT.json
      a CiA 301 slave, node NODE_ID, built on python-canopen's LocalNode from EDS
      (selftest_canopen.eds): SDO server, NMT slave with heartbeat producer, one
      synchronous RPDO and TPDO, mapped as the master configures them over SDO.
  selftest_canopen.py master EDS OUT.json
      python-canopen's RemoteNode driving it: SDO reads and writes (expedited,
      segmented), the PDO mapping over SDO, NMT state changes confirmed by
      heartbeats, the TPDO/RPDO exchange driven by python-canopen's SYNC producer
      at 50 Hz and 100 Hz.

Each writes what it did to OUT.json, frames named by their kernel timestamps,
which every receiver on vcan (candump included) sees alike; the host compares
both with candump's log of the bus (test_selftest.py, cia301.py) and takes the
figures from them. The device starts (boot-up message) only once the master
listens: files in $TMPDIR or /tmp, the script's and hilpy's alike. HIL_T0 (the VM's
/proc/uptime when the script started hilpy) gives the time to a running
interpreter.

Before each NMT command that changes what a SYNC does, the master waits until
the device has counted every SYNC the master saw (0x2100:3, over SDO), so that
where a phase ends does not hang on timing; the device logs which RPDO (by
timestamp) it applied at each SYNC.

The waits are bounded and count events, not time: the PDO phases collect until
they have MIN_EXCHANGES exchanges and MIN_PHASE_S seconds, for at most
PHASE_BOUND_S; a slow VM collects longer instead of failing.
"""
import json
import os
import resource
import struct
import sys
import time

NODE_ID = 0x2A
TMP = os.environ.get("TMPDIR", "/tmp")      # the script's (selftest_canopen.sh)
MASTER_READY = os.path.join(TMP, "canopen-master.ready")
STOP = os.path.join(TMP, "canopen.stop")
SDO_TIMEOUT_S = 10.0       # python-canopen's default 0.3 s is shorter than a stall here
WAIT_BOUND_S = 120.0       # any single wait for the other node
MIN_EXCHANGES = 150        # SYNC -> TPDO -> RPDO round trips per rate
MIN_PHASE_S = 5.0          # and at least this long, for the rate figures
PHASE_BOUND_S = 90.0
STOPPED_SYNCS = 20         # SYNCs sent while the device is STOPPED (no TPDO may answer)
RTT_SAMPLES = 200          # expedited uploads timed for the SDO round trip
SYNC_RATES_HZ = (50, 100)

# NMT states in the heartbeat (CiA 301 7.2.8.3.2.1)
BOOTUP, STOPPED, OPERATIONAL, PREOP = 0x00, 0x04, 0x05, 0x7F


def boottime():
    """The VM's /proc/uptime clock, in seconds."""
    return time.clock_gettime(time.CLOCK_BOOTTIME)


def startup_figures():
    """Seconds from the script's hilpy call to this line, then to canopen imported."""
    t_main = boottime()
    t0 = time.perf_counter()
    import can  # noqa: F401  (the import is what is timed)
    import canopen  # noqa: F401
    import_s = time.perf_counter() - t0
    start_s = t_main - float(os.environ["HIL_T0"]) if os.environ.get("HIL_T0") else None
    return {"interpreter_start_s": start_s, "import_can_canopen_s": import_s}


def guarded(log):
    """Wraps a bus callback so that an exception lands in log (python-canopen would
    only log it and go on)."""
    def wrap(fn):
        def call(*args):
            try:
                fn(*args)
            except Exception as e:  # noqa: BLE001 (reported to the host, which fails)
                log.append("%s: %r" % (fn.__name__, e))
        return call
    return wrap


def wait_for(cond, what, bound=WAIT_BOUND_S, step=0.01):
    """Polls cond() every `step` s until it holds; TimeoutError naming `what` after `bound` s."""
    end = time.monotonic() + bound
    while not cond():
        if time.monotonic() > end:
            raise TimeoutError("no %s within %.0f s" % (what, bound))
        time.sleep(step)


def connect(canopen):
    """A python-canopen network on python-can's socketcan interface, $HIL_IFACE."""
    net = canopen.Network()
    net.connect(interface="socketcan", channel=os.environ.get("HIL_IFACE", "vcan0"))
    return net


# ---------------------------------------------------------------- device

class Device:
    """A CiA 301 slave emulated on LocalNode. python-canopen's LocalNode serves SDO and
    produces heartbeats; what it leaves to the application is done here (on the
    notifier thread, in frame order): the boot-up after a reset, resetting the
    communication area, reading the PDO configuration on the way to OPERATIONAL,
    applying the synchronous RPDO and sending the synchronous TPDO at each SYNC."""

    def __init__(self, canopen, net, eds):
        self.canopen = canopen
        self.net = net
        self.node = canopen.LocalNode(NODE_ID, eds)
        self.log = {"nmt": [], "syncs": [], "pdo_config": [], "rpdo_received": 0, "errors": []}
        g = guarded(self.log["errors"])
        self.on_nmt, self.on_sync, self.on_rpdo = g(self.on_nmt), g(self.on_sync), g(self.on_rpdo)
        net.add_node(self.node)
        net.unsubscribe(0, self.node.nmt.on_command)
        net.subscribe(0, self.on_nmt)
        net.subscribe(0x80, self.on_sync)
        self.pdo_cobs = []
        self.pending = None          # last RPDO (data, timestamp), applied at the next SYNC
        self.applied_t = None        # timestamp of the RPDO applied last
        self.sync_count = 0          # SYNCs answered in OPERATIONAL (the TPDO's counter)
        self.syncs_received = 0      # every SYNC (0x2100:3)

    def boot(self):
        """Boot-up message, then PRE-OPERATIONAL with the heartbeat of 0x1017."""
        self.node.nmt.send_command(0x81)
        self.node.nmt.send_command(0x80)

    def state(self):
        return self.node.nmt._state

    def on_nmt(self, can_id, data, timestamp):
        cmd, target = data[0], data[1]
        if target not in (0, NODE_ID):
            return
        self.log["nmt"].append({"t": timestamp, "cmd": cmd})
        if cmd in (0x81, 0x82):
            # Reset node / communication: the communication area (0x1000-0x1FFF)
            # back to the EDS values, the application area too on reset node.
            self.node.nmt.stop_heartbeat()
            for index in list(self.node.data_store):
                if cmd == 0x81 or index < 0x2000:
                    del self.node.data_store[index]
            self.pdo_off()
            self.boot()
            return
        self.node.nmt.on_command(can_id, data, timestamp)
        if self.state() == OPERATIONAL and not self.pdo_cobs:
            self.pdo_on()

    def pdo_on(self):
        """The PDO configuration, as the master wrote it over SDO, into force."""
        node = self.node
        node.tpdo.read()
        node.rpdo.read()
        config = []
        for kind, maps in (("tpdo", node.tpdo), ("rpdo", node.rpdo)):
            for n, m in maps.map.items():
                config.append({"pdo": kind, "n": n, "cob_id": m.cob_id, "enabled": m.enabled,
                               "trans_type": m.trans_type,
                               "map": [[v.index, v.subindex, v.length] for v in m.map]})
                if m.enabled:
                    self.pdo_cobs.append((m.cob_id, m.on_message))
        self.log["pdo_config"].append(config)
        if node.rpdo[1].enabled and self.on_rpdo not in node.rpdo[1].callbacks:
            node.rpdo[1].add_callback(self.on_rpdo)

    def pdo_off(self):
        for cob, cb in self.pdo_cobs:
            self.net.unsubscribe(cob, cb)
        self.pdo_cobs = []
        self.pending = self.applied_t = None

    def on_rpdo(self, pdo_map):
        self.log["rpdo_received"] += 1
        if self.state() == OPERATIONAL:
            self.pending = ([(v.index, v.subindex, v.get_data()) for v in pdo_map.map], pdo_map.timestamp)

    def on_sync(self, can_id, data, timestamp):
        node = self.node
        self.syncs_received += 1
        node.set_data(0x2100, 3, struct.pack("<I", self.syncs_received))
        state = self.state()
        tpdo = node.tpdo[1]
        if state != OPERATIONAL or not self.pdo_cobs or not tpdo.enabled or tpdo.trans_type != 1:
            self.log["syncs"].append({"t": timestamp, "state": state})
            return
        if self.pending is not None:        # RPDO data to the mapped objects
            objs, self.applied_t = self.pending
            for index, sub, raw in objs:
                node.set_data(index, sub, raw)
            self.pending = None
        self.sync_count += 1                # the application's part
        applied = node.get_data(0x2200, 1)
        node.set_data(0x2100, 1, struct.pack("<H", self.sync_count & 0xFFFF))
        node.set_data(0x2100, 2, applied)
        for v in tpdo.map:                  # the mapped objects, sampled, sent
            v.set_data(node.get_data(v.index, v.subindex))
        tpdo.transmit()
        self.log["syncs"].append({"t": timestamp, "state": state, "k": self.sync_count,
                                  "applied": struct.unpack("<I", applied)[0], "rpdo_t": self.applied_t})


def run_device(eds, out):
    """The device's whole run: up, booted once the master listens, until STOP; its log to out."""
    fig = startup_figures()
    import canopen
    net = connect(canopen)
    dev = Device(canopen, net, eds)
    wait_for(lambda: os.path.exists(MASTER_READY), "master")
    dev.boot()
    wait_for(lambda: os.path.exists(STOP), "end of the test", bound=600, step=0.05)
    time.sleep(0.2)
    net.disconnect()
    fig["max_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    dev.log["figures"] = fig
    dev.log["final_state"] = dev.state()
    dev.log["data_2000"] = [dev.node.get_data(0x2000, s).hex() for s in (1, 2, 3)]
    with open(out, "w") as f:
        json.dump(dev.log, f, indent=1)


# ---------------------------------------------------------------- master

class Master:
    """python-canopen's RemoteNode for the device, every SDO transfer and NMT command
    it makes logged in order, heartbeats, SYNCs and TPDOs with their timestamps."""

    def __init__(self, canopen, net, eds):
        self.canopen = canopen
        self.net = net
        self.node = canopen.RemoteNode(NODE_ID, eds)
        net.add_node(self.node)
        self.node.sdo.RESPONSE_TIMEOUT = SDO_TIMEOUT_S
        self.sdo_ops, self.nmt, self.heartbeats, self.syncs, self.tpdos, self.rpdos = [], [], [], [], [], []
        self.errors = []
        self.on_tpdo = guarded(self.errors)(self.on_tpdo)
        self._wrap_sdo()
        self.node.nmt.add_heartbeat_callback(self._on_heartbeat)
        net.subscribe(0x80, lambda cob, data, t: self.syncs.append(t))

    def _wrap_sdo(self):
        """Every upload and download, python-canopen's own included (PDO save/read),
        goes into sdo_ops with its data and duration."""
        sdo = self.node.sdo
        upload, download = sdo.upload, sdo.download

        def logged_upload(index, subindex):
            t0 = time.perf_counter()
            data = upload(index, subindex)
            self.sdo_ops.append({"op": "upload", "index": index, "sub": subindex, "data": data.hex(),
                                 "s": time.perf_counter() - t0})
            return data

        def logged_download(index, subindex, data, force_segment=False):
            t0 = time.perf_counter()
            download(index, subindex, data, force_segment)
            self.sdo_ops.append({"op": "download", "index": index, "sub": subindex, "data": bytes(data).hex(),
                                 "force_segment": force_segment, "s": time.perf_counter() - t0})

        sdo.upload, sdo.download = logged_upload, logged_download

    def _on_heartbeat(self, state):
        self.heartbeats.append((self.node.nmt.timestamp, state))

    def command(self, name, expect):
        """An NMT command, then the heartbeats until one reports the state `expect`."""
        n = len(self.heartbeats)
        t = time.time()
        self.node.nmt.state = name
        self.nmt.append({"t": t, "cmd": self.canopen.nmt.NMT_COMMANDS[name], "name": name})
        self.wait_state(expect, n)

    def wait_state(self, state, since):
        wait_for(lambda: any(s == state for _t, s in self.heartbeats[since:]),
                 "heartbeat with state 0x%02X" % state)

    def on_tpdo(self, pdo_map):
        k, echo = pdo_map.map[0].raw, pdo_map.map[1].raw
        self.tpdos.append({"t": pdo_map.timestamp, "k": k, "echo": echo})
        value = setpoint_for(k)
        rpdo = self.node.rpdo[1]
        rpdo.map[0].raw = value
        rpdo.transmit()
        self.rpdos.append(value)

    def configure_pdos(self):
        """TPDO1: 0x2100:1 and :2 on SYNC; RPDO1: 0x2200:1, applied at SYNC; written by
        python-canopen's save() and read back over SDO."""
        node = self.node
        for maps, cob, objs in ((node.tpdo, 0x180, [(0x2100, 1), (0x2100, 2)]),
                                (node.rpdo, 0x200, [(0x2200, 1)])):
            maps.read(from_od=True)
            m = maps[1]
            m.clear()
            for index, sub in objs:
                m.add_variable(index, sub)
            m.cob_id, m.trans_type, m.enabled = cob + NODE_ID, 1, True
            m.save()
            maps.read()
        node.tpdo[1].add_callback(self.on_tpdo)

    def run_sync(self, rate, enough, what, bound=PHASE_BOUND_S):
        """python-canopen's SYNC producer at `rate` until enough(), then until the
        device has counted every SYNC this master saw. Returns the phase's record."""
        n_s, t0 = len(self.syncs), time.time()
        self.net.sync.start(1.0 / rate)
        wait_for(enough, what, bound=bound)
        self.net.sync.stop()
        t1 = time.time()
        counter = self.node.sdo[0x2100][3]
        wait_for(lambda: counter.raw == len(self.syncs), "device counting every SYNC", step=0.05)
        return {"rate_hz": rate, "t_start": t0, "t_stop": t1, "syncs_seen": len(self.syncs) - n_s}

    def sync_phase(self, rate):
        """SYNC at `rate` until MIN_EXCHANGES TPDOs and MIN_PHASE_S, then every SYNC answered."""
        n_t, t0 = len(self.tpdos), time.time()
        phase = self.run_sync(rate, lambda: len(self.tpdos) - n_t >= MIN_EXCHANGES
                              and time.time() - t0 >= MIN_PHASE_S, "%d TPDOs at %d Hz" % (MIN_EXCHANGES, rate))
        wait_for(lambda: len(self.tpdos) - n_t >= phase["syncs_seen"], "TPDO for every SYNC")
        phase["tpdos"] = len(self.tpdos) - n_t
        return phase


def setpoint_for(k):
    """The set-point the master answers TPDO k with (the host recomputes it)."""
    return 0x5A000000 | (k & 0xFFFF)


def run_master(eds, out):
    """The master's whole sequence (module doc); its log to out."""
    fig = startup_figures()
    import canopen
    net = connect(canopen)
    m = Master(canopen, net, eds)
    sdo = m.node.sdo
    open(MASTER_READY, "w").close()
    m.wait_state(BOOTUP, 0)
    m.wait_state(PREOP, 0)
    log = {"figures": fig}

    # SDO, expedited: 4, 1 and 2 bytes up; 4, 2 and 1 bytes down and back.
    sdo[0x1000].raw
    sdo[0x1018][1].raw
    sdo[0x1001].raw
    sdo[0x2000][2].raw
    sdo[0x2000][1].raw = 0x12345678
    sdo[0x2000][2].raw = -1234
    sdo[0x2000][3].raw = 0xA5
    for s in (1, 2, 3):
        sdo[0x2000][s].raw
    # Segmented: a string up (size indicated), a longer one down and back up;
    # a DOMAIN of three bytes goes down segmented (python-canopen forces it), up expedited.
    sdo[0x1008].raw
    sdo[0x2001].raw = "segmented download: 45 bytes in 7 segments..."
    sdo[0x2001].raw
    sdo[0x2002].raw = b"\x01\x02\x03"
    sdo[0x2002].raw
    # The round trip time: the same expedited upload, many times.
    n0 = len(m.sdo_ops)
    for _ in range(RTT_SAMPLES):
        sdo[0x2000][1].raw
    log["rtt_ops"] = [n0, len(m.sdo_ops)]
    # Heartbeat producer from 100 ms to 50 ms (expedited 2 bytes).
    sdo[0x1017].raw = 50
    m.configure_pdos()

    m.command("OPERATIONAL", OPERATIONAL)
    log["phases"] = [m.sync_phase(rate) for rate in SYNC_RATES_HZ]
    m.command("STOPPED", STOPPED)
    n_s = len(m.syncs)
    log["stopped_phase"] = m.run_sync(SYNC_RATES_HZ[0], lambda: len(m.syncs) - n_s >= STOPPED_SYNCS,
                                      "%d SYNCs while STOPPED" % STOPPED_SYNCS, bound=WAIT_BOUND_S)
    m.command("PRE-OPERATIONAL", PREOP)
    # Reset communication: boot-up, PRE-OPERATIONAL, the communication area back to
    # the EDS values (TPDO invalid again, heartbeat 100 ms), the application area kept.
    n = len(m.heartbeats)
    m.command("RESET COMMUNICATION", BOOTUP)
    m.wait_state(PREOP, n)
    sdo[0x1800][1].raw
    sdo[0x1017].raw
    sdo[0x2000][1].raw
    time.sleep(0.5)         # a few heartbeats at 100 ms again, for the figures
    net.disconnect()
    fig["max_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    log.update(errors=m.errors, sdo_ops=m.sdo_ops, nmt=m.nmt, heartbeats=m.heartbeats, syncs=m.syncs,
               tpdos=m.tpdos, rpdos=m.rpdos, node_id=NODE_ID)
    with open(out, "w") as f:
        json.dump(log, f, indent=1)


def main(argv):
    """Command line: device|master EDS OUT.json."""
    if len(argv) != 4 or argv[1] not in ("device", "master"):
        sys.stderr.write("usage: selftest_canopen.py device|master EDS OUT.json\n")
        return 2
    (run_device if argv[1] == "device" else run_master)(argv[2], argv[3])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
