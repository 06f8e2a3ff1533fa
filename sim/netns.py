"""Two "hosts" on one Linux machine (issue 14 item 1): a pair of network namespaces joined
by a link, with the addresses assigned inside the namespaces only, and a user-space link
emulator for delay and loss where the kernel has no `netem` qdisc.

Links (`NetnsPair(kind=...)`):
  veth   a veth pair, one end in each namespace (`ip link set ... down` cuts it)
  netem  a veth pair with `tc qdisc ... netem delay D J loss P` on both ends (where it exists)
  relay  a TUN device in each namespace and this module's relay process between them
         (`python -m swerve.sim.netns relay ...`): it reads every IP packet one namespace
         sends, drops it with probability `loss`, and writes it into the other namespace
         after a delay drawn uniformly from [delay - jitter, delay + jitter] (netem's default
         jitter), never before the packet ahead of it (no reordering) -- so TCP sees real
         loss and delay.

Names are unique per pair (pid + a random tag), so parallel runs never collide; `close()`
(also on `with` exit and at interpreter exit) deletes both namespaces, which removes their
links, and stops the relay. Needs root and `ip`; `unavailable()` says why not."""

from __future__ import annotations

import argparse
import atexit
import ctypes
import fcntl
import heapq
import os
import random
import secrets
import shutil
import signal
import struct
import subprocess
import sys
import threading
import time

CLONE_NEWNET = 0x40000000
TUNSETIFF = 0x400454CA
IFF_TUN, IFF_NO_PI = 0x0001, 0x1000
PR_SET_PDEATHSIG = 1
SUBNET = "10.47.0"  # inside the pair's own namespaces only: no clash with anything outside


def unavailable() -> str | None:
    """Why namespaces cannot be made here (None: they can)."""
    if os.geteuid() != 0:
        return "not root (network namespaces need CAP_SYS_ADMIN)"
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2)"
    probe = f"swprobe{os.getpid()}"
    r = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if r.returncode != 0:
        return f"`ip netns add` failed: {r.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    r = subprocess.run(["ip", *args], capture_output=True, text=True)
    if check and r.returncode != 0:
        raise OSError(f"ip {' '.join(args)}: {r.stderr.strip()}")
    return r


def netem_available() -> bool:
    """Whether this kernel has the netem qdisc (many container kernels do not)."""
    ns = f"swnetem{os.getpid()}"
    _ip("netns", "add", ns)
    try:
        r = subprocess.run(["ip", "netns", "exec", ns, "tc", "qdisc", "add", "dev", "lo",
                            "root", "netem", "delay", "1ms"], capture_output=True, text=True)
        return r.returncode == 0
    finally:
        _ip("netns", "del", ns, check=False)


class NetnsPair:
    """Namespaces `a` and `b` (addresses `addr_a`, `addr_b`) joined by a link of `kind`."""

    def __init__(self, kind: str = "veth", delay_ms: float = 0.0, jitter_ms: float = 0.0,
                 loss: float = 0.0, seed: int = 0) -> None:
        if kind not in ("veth", "netem", "relay"):
            raise ValueError(f"link kind {kind!r}: one of veth, netem, relay")
        tag = f"{os.getpid() % 100000}{secrets.token_hex(2)}"
        self.kind = kind
        self.a, self.b = f"swa{tag}", f"swb{tag}"
        self.dev_a, self.dev_b = f"swa{tag}"[:15], f"swb{tag}"[:15]
        self.addr_a, self.addr_b = f"{SUBNET}.1", f"{SUBNET}.2"
        self.relay: subprocess.Popen | None = None
        self.relay_report = ""  # the relay's counts per direction, once closed
        self.closed = False
        atexit.register(self.close)
        try:
            for ns in (self.a, self.b):
                _ip("netns", "add", ns)
                _ip("-n", ns, "link", "set", "lo", "up")
            if kind in ("veth", "netem"):
                _ip("link", "add", self.dev_a, "type", "veth", "peer", "name", self.dev_b)
                _ip("link", "set", self.dev_a, "netns", self.a)
                _ip("link", "set", self.dev_b, "netns", self.b)
                if kind == "netem":
                    for ns, dev in ((self.a, self.dev_a), (self.b, self.dev_b)):
                        cmd = ["tc", "qdisc", "add", "dev", dev, "root", "netem", "delay",
                               f"{delay_ms}ms", f"{jitter_ms}ms", "loss", f"{100 * loss}%"]
                        r = subprocess.run(["ip", "netns", "exec", ns, *cmd],
                                           capture_output=True, text=True)
                        if r.returncode != 0:
                            raise OSError(f"{' '.join(cmd)}: {r.stderr.strip()}")
            else:
                self.relay = subprocess.Popen(
                    [sys.executable, "-m", "swerve.sim.netns", "relay", self.a, self.dev_a,
                     self.b, self.dev_b, "--delay-ms", str(delay_ms), "--jitter-ms",
                     str(jitter_ms), "--loss", str(loss), "--seed", str(seed)],
                    stdout=subprocess.PIPE, text=True)
                line = self.relay.stdout.readline()  # the TUN devices exist once it says so
                if line.strip() != "ready":
                    raise OSError(f"link relay did not start: {line.strip()!r}")
            for ns, dev, addr in ((self.a, self.dev_a, self.addr_a),
                                  (self.b, self.dev_b, self.addr_b)):
                _ip("-n", ns, "addr", "add", f"{addr}/24", "dev", dev)
                _ip("-n", ns, "link", "set", dev, "up")
        except BaseException:
            self.close()
            raise

    def exec(self, ns: str, cmd: list[str]) -> list[str]:
        """`cmd` run inside namespace `ns`."""
        return ["ip", "netns", "exec", ns, *cmd]

    def set_link(self, up: bool) -> None:
        """Cut (down) or restore (up) the link at namespace a's end (a veth's carrier goes
        with it on both ends; a TUN device down drops what the relay would write)."""
        _ip("-n", self.a, "link", "set", self.dev_a, "up" if up else "down")
        if up and self.kind == "relay":
            _ip("-n", self.a, "addr", "replace", f"{self.addr_a}/24", "dev", self.dev_a)

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        if self.relay is not None and self.relay.poll() is None:
            self.relay.terminate()
            try:
                self.relay_report = self.relay.communicate(timeout=5)[0] or ""
            except subprocess.TimeoutExpired:
                self.relay.kill()
                self.relay.wait()
        for ns in (self.a, self.b):
            _ip("netns", "del", ns, check=False)

    def __enter__(self) -> "NetnsPair":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# ------------------------------------------------------------------------- the relay

def _setns(name: str) -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    fd = os.open(f"/var/run/netns/{name}", os.O_RDONLY)
    try:
        if libc.setns(fd, CLONE_NEWNET) != 0:
            err = ctypes.get_errno()
            raise OSError(err, f"setns {name}: {os.strerror(err)}")
    finally:
        os.close(fd)


def _tun(name: str) -> int:
    fd = os.open("/dev/net/tun", os.O_RDWR)
    fcntl.ioctl(fd, TUNSETIFF, struct.pack("16sH", name.encode(), IFF_TUN | IFF_NO_PI))
    return fd


class Direction:
    """One way of the relay: read packets from `src`, write them to `dst` when due."""

    def __init__(self, src: int, dst: int, delay_s: float, jitter_s: float, loss: float,
                 rng: random.Random, stop: threading.Event) -> None:
        self.src, self.dst = src, dst
        self.delay_s, self.jitter_s, self.loss, self.rng = delay_s, jitter_s, loss, rng
        self.stop = stop
        self.queue: list = []
        self.cv = threading.Condition()
        self.last_due = 0.0
        self.seq = 0
        self.forwarded = self.dropped = self.failed = 0

    def reader(self) -> None:
        while not self.stop.is_set():
            try:
                pkt = os.read(self.src, 65535)
            except OSError:
                if self.stop.is_set():
                    return
                time.sleep(0.01)  # the device is down: nothing to read
                continue
            now = time.monotonic()
            with self.cv:
                if self.rng.random() < self.loss:
                    self.dropped += 1
                    continue
                d = self.delay_s + self.rng.uniform(-self.jitter_s, self.jitter_s)
                due = max(now + max(0.0, d), self.last_due)  # FIFO: no reordering
                self.last_due = due
                self.seq += 1
                heapq.heappush(self.queue, (due, self.seq, pkt))
                self.cv.notify()

    def writer(self) -> None:
        while not self.stop.is_set():
            with self.cv:
                while not self.queue and not self.stop.is_set():
                    self.cv.wait(0.1)
                if self.stop.is_set():
                    return
                due, _, pkt = self.queue[0]
                wait = due - time.monotonic()
                if wait > 0:
                    self.cv.wait(min(wait, 0.05))
                    continue
                heapq.heappop(self.queue)
            try:
                os.write(self.dst, pkt)
                self.forwarded += 1
            except OSError:  # the other end is down: the packet is lost, as on a wire
                self.failed += 1


def relay_main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="python -m swerve.sim.netns relay")
    ap.add_argument("ns_a")
    ap.add_argument("dev_a")
    ap.add_argument("ns_b")
    ap.add_argument("dev_b")
    ap.add_argument("--delay-ms", type=float, default=0.0)
    ap.add_argument("--jitter-ms", type=float, default=0.0)
    ap.add_argument("--loss", type=float, default=0.0)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)  # dies with its test
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    _setns(a.ns_a)
    fa = _tun(a.dev_a)
    _setns(a.ns_b)
    fb = _tun(a.dev_b)
    rng = random.Random(a.seed)
    dirs = [Direction(fa, fb, a.delay_ms / 1e3, a.jitter_ms / 1e3, a.loss, rng, stop),
            Direction(fb, fa, a.delay_ms / 1e3, a.jitter_ms / 1e3, a.loss, rng, stop)]
    threads = [threading.Thread(target=f, daemon=True) for d in dirs for f in (d.reader,
                                                                               d.writer)]
    for t in threads:
        t.start()
    print("ready", flush=True)
    while not stop.wait(0.2):
        pass
    for name, d in zip(("a->b", "b->a"), dirs):
        print(f"{name} forwarded {d.forwarded} dropped {d.dropped} failed {d.failed}",
              flush=True)
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "relay":
        sys.exit(relay_main(sys.argv[2:]))
    print("usage: python -m swerve.sim.netns relay NS_A DEV_A NS_B DEV_B [...]",
          file=sys.stderr)
    sys.exit(2)
