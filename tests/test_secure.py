"""The security profile (issue 14 items 3-4): `swerve certs`, routers with mutual TLS and the
access-control list derived from the graph, a user's Zenoh JSON5 file under the router's
config. Real Zenoh sessions the tests open themselves, on loopback; the robot is the OI
simulator on a pty behind the real driver process."""

import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
import zenoh

from swerve.common import messages as M
from swerve.common.access import access_control, identities
from swerve.services.bus import Bus, make_config
from swerve.services.certs import hosts_of, make_certs
from swerve.services.graph_loader import SHIPPED, load_graph, on_this_machine
from swerve.services.security import router_config
from swerve.services.supervisor import free_port

from helpers import run_cli, wait_until

DEPLOY = Path(__file__).resolve().parents[1] / "deploy"
CLI = [sys.executable, "-m", "swerve.services.cli"]


def swerve(*args) -> subprocess.CompletedProcess:
    """`swerve ARGS` in-process (helpers.run_cli: the credentials, refusals at load -- one
    process's work, no interpreter start); the secure games below run real processes."""
    return run_cli(args)


@pytest.fixture(scope="module")
def creds(tmp_path_factory):
    """One CA for both shipped graphs (their identities differ), and a second, foreign CA."""
    d = tmp_path_factory.mktemp("certs")
    for g in SHIPPED.values():
        make_certs(d, load_graph(g))
    other = tmp_path_factory.mktemp("other-ca")
    make_certs(other, load_graph(SHIPPED["pursuit"]))
    return d, other


class Router:
    """A router of graph `g`'s machine with the secure profile, on a free loopback port."""

    def __init__(self, scenario: str, d: Path) -> None:
        self.port = free_port()
        self.g = on_this_machine(load_graph(SHIPPED[scenario]), self.port, proto="tls")
        self.ep = f"tls/127.0.0.1:{self.port}"
        self.session = zenoh.open(router_config(self.g, self.g.start_on, d))
        self.d = d

    def key(self, topic: str) -> str:
        return f"swerve/{self.g.game}/{topic}"

    def client(self, identity: str, d: Path | None = None) -> zenoh.Session:
        return zenoh.open(make_config(mode="client", connect=[self.ep],
                                      tls={"dir": str(d or self.d), "identity": identity}))

    def node_bus(self, node: str, game: str | None = None) -> Bus:
        n = self.g.node(node)
        return Bus(node if n.service != "irobot" else "irobot", game or self.g.game,
                   self.node_cfg(node))

    def node_cfg(self, node: str) -> dict:
        n = self.g.node(node)
        return {"mode": "client", "connect": [self.ep],
                "tls": {"dir": str(self.d), "identity": node},
                "declared": {"game": self.g.game, "inputs": list(n.inputs),
                             "outputs": list(n.outputs)}}

    def close(self) -> None:
        self.session.close()


# ---------------------------------------------------------------- the profile, pure

def test_the_acl_grants_each_node_its_declared_topics_only():
    g = load_graph(SHIPPED["pursuit"])
    acl = access_control(g)
    rules = {r["id"]: r for r in acl["rules"]}
    root = f"swerve/{g.game}"
    assert acl["default_permission"] == "deny"
    pursuer_puts = set(rules["node-pursuer-put"]["key_exprs"])
    assert pursuer_puts == {f"{root}/estimate", f"{root}/u", f"{root}/stats/pursuer"}
    assert set(rules["node-control-update-put"]["key_exprs"]) == {
        f"{root}/partition", f"{root}/stats/control-update"}
    # the evader cannot send `event` (so no forged `end`); the plant can (capture, end)
    assert f"{root}/event" not in rules["node-evader-put"]["key_exprs"]
    assert f"{root}/event" in rules["node-plant-put"]["key_exprs"]
    assert set(rules["node-pursuer-sub"]["key_exprs"]) == {
        f"{root}/{t}" for t in ("measurement", "partition", "truth", "event")}
    # the monitor publishes nothing; every identity has a subject by its common name
    monitor = [r for r in acl["rules"] if r["id"].startswith("monitor")]
    assert not any("put" in r["messages"] and r["flows"] == ["ingress"] for r in monitor)
    # ... but its own liveliness tokens (the recorder's, the viewer's), no node's
    assert [(r["messages"], r["key_exprs"]) for r in monitor if r["flows"] == ["ingress"]
            and "liveliness_token" in r["messages"]] == [
        (["liveliness_token"], [f"{root}/alive/foxglove", f"{root}/alive/recorder"])]
    assert {s["cert_common_names"][0] for s in acl["subjects"]} == set(identities(g))


def test_a_driver_is_granted_its_robots_scoped_keys():
    g = load_graph(SHIPPED["left-turn"])
    rules = {r["id"]: r for r in access_control(g)["rules"]}
    root = f"swerve/{g.game}"
    assert rules["node-irobot-evader-sub"]["key_exprs"] == [f"{root}/robot/evader/drive",
                                                            f"{root}/robot/evader/estop"]
    # the operator's e-stop is put on **/estop: the driver is sent that key too
    assert f"{root}/**/estop" in rules["node-irobot-evader-recv"]["key_exprs"]
    assert f"{root}/**/estop" not in rules["node-lt-evader-recv"]["key_exprs"]
    assert rules["node-irobot-evader-alive"]["key_exprs"] == [f"{root}/robot/evader/alive/irobot"]
    assert f"{root}/robot/evader/drive" in rules["node-lt-evader-put"]["key_exprs"]
    assert f"{root}/robot/evader/drive" not in rules["node-lt-pursuer-put"]["key_exprs"]


# ---------------------------------------------------------------- swerve certs

def test_certs_writes_a_ca_and_credentials_with_the_graphs_hosts(tmp_path):
    from cryptography import x509
    graph = tmp_path / "g.toml"
    graph.write_text((DEPLOY / "two-computer.toml").read_text()
                     .replace('listen = ["tcp/127.0.0.1:7448"]', 'listen = ["tls/10.1.2.3:7448"]')
                     .replace('listen = ["tcp/127.0.0.1:7447"]',
                              'listen = ["tls/sim-host.lan:7447"]'))
    d = tmp_path / "c"
    r = swerve("certs", d, "--graph", graph, "--extra", "foxglove")
    assert r.returncode == 0, r.stderr
    names = ["sim-host", "update-host", "plant", "pursuer", "evader", "control-update",
             "monitor", "operator", "foxglove"]
    ca = x509.load_pem_x509_certificate((d / "ca.pem").read_bytes())
    for n in names:
        cert = x509.load_pem_x509_certificate((d / f"{n}.pem").read_bytes())
        assert cert.subject.rfc4514_string() == f"CN={n}"
        assert cert.issuer == ca.subject
        cert.verify_directly_issued_by(ca)
        san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
        assert {"sim-host.lan", "localhost"} <= set(san.get_values_for_type(x509.DNSName))
        assert {str(a) for a in san.get_values_for_type(x509.IPAddress)} >= {"10.1.2.3",
                                                                                "127.0.0.1"}
        assert stat.S_IMODE((d / f"{n}.key").stat().st_mode) == 0o600
    # a later --extra is signed by the same CA; what is there is kept
    before = (d / "plant.pem").read_bytes()
    r = swerve("certs", d, "--graph", graph, "--extra", "recorder")
    assert r.returncode == 0 and "CA kept" in r.stdout, r.stderr
    assert (d / "plant.pem").read_bytes() == before
    x509.load_pem_x509_certificate((d / "recorder.pem").read_bytes()).verify_directly_issued_by(ca)


@pytest.mark.parametrize("args,match", [
    (["certs", "{d}", "--graph", "no-such.toml"], "no such launch graph"),
    (["certs", "{d}", "--graph", "{g}", "--extra", "plant"], "identity 'plant' named twice"),
    (["certs", "{d}", "--graph", "{g}", "--extra", "../x"], "is not an identity name"),
    (["certs", "{d}", "--graph", "{g}", "--days", "0"], r"--days 0 is out of range"),
    (["certs", "{full}", "--graph", "{g}"], "is not empty and holds no ca.pem"),
    (["certs", "--graph", "{g}"], "required: dir"),
])
def test_certs_bad_input_is_one_line_exit_2(tmp_path, args, match):
    full = tmp_path / "full"
    full.mkdir()
    (full / "x").write_text("x")
    args = [a.format(d=tmp_path / "c", g=SHIPPED["pursuit"], full=full) for a in args]
    r = swerve(*args)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert match in r.stderr
    assert not (tmp_path / "c").exists()


def test_hosts_skip_wildcards():
    g = load_graph(DEPLOY / "two-computer.toml")
    assert hosts_of(g) == ["localhost", "127.0.0.1"]


# ---------------------------------------------------------------- real sessions, one router

def test_no_or_a_foreign_certificate_cannot_connect(creds):
    d, other = creds
    r = Router("pursuit", d)
    try:
        cfg = make_config(mode="client", connect=[r.ep])  # TLS, no client certificate
        cfg.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(str(d / "ca.pem")))
        with pytest.raises(zenoh.ZError, match="Unable to connect"):
            zenoh.open(cfg)
        with pytest.raises(zenoh.ZError, match="Unable to connect"):  # plain TCP on the port
            zenoh.open(make_config(mode="client", connect=[f"tcp/127.0.0.1:{r.port}"]))
        with pytest.raises(zenoh.ZError, match="Unable to connect"):  # another CA's plant
            r.client("plant", other)
        # another CA's certificate, trusting ours: the router refuses the client certificate
        cfg = make_config(mode="client", connect=[r.ep], tls={"dir": str(other),
                                                              "identity": "plant"})
        cfg.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(str(d / "ca.pem")))
        with pytest.raises(zenoh.ZError, match="Unable to connect"):
            zenoh.open(cfg)
        r.client("plant").close()  # ours connects
    finally:
        r.close()


def partition(h, version: int) -> M.PartitionMsg:
    n = 5
    return M.PartitionMsg(h, version, n, 10.0, b"\x00" * ((n * n + 3) // 4),
                          ("min_distance", "max_distance"), 0.5, 1.0, 1.2, 6, 123.4)


def test_an_unauthorised_identity_cannot_put_a_partition_truth_or_u(creds):
    d, _ = creds
    r = Router("pursuit", d)
    pursuer = r.node_bus("pursuer")
    update = r.node_bus("control-update")
    plant = r.node_bus("plant")
    got = []
    pursuer.subscribe("partition", got.append)
    intruders = {n: r.client(n) for n in ("evader", "plant", "monitor", "operator")}
    try:
        time.sleep(0.3)
        huge = partition(M.stamp("control-update", 10**9), 2 ** 53 - 1)

        def forge() -> None:
            for s in intruders.values():
                for _ in range(5):
                    s.put(r.key("partition"), M.encode(huge))
                    s.put(r.key("partition"), b"junk")
        forge()
        time.sleep(0.5)
        st = pursuer.stats["partition"]
        assert (st.received, st.rejected, got) == (0, 0, [])
        # the path works: the control update's real one arrives
        update.publish("partition", lambda h: partition(h, 1))
        assert wait_until(lambda: st.received == 1, 5)
        forge()
        time.sleep(0.5)
        assert (st.received, st.rejected) == (1, 0)
        # forged truth rows and 1 MiB of junk on `u` (the plant reads u): refused at the router
        pursuer.subscribe("truth", got.append)
        plant.subscribe("u", got.append)
        time.sleep(0.3)
        del got[:]
        row = M.encode(M.PlantTruth(M.stamp("plant", 1), 0.0, 9.0, 9.0, 0.0, 0.0))
        for name, s in intruders.items():
            for _ in range(3):
                if name != "plant":  # the plant writes truth
                    s.put(r.key("truth"), row)
                s.put(r.key("u"), b"\x00" * (1 << 20))
        time.sleep(0.5)
        assert got == [] and pursuer.stats["truth"].received == 0
        assert plant.stats["u"].received == plant.stats["u"].rejected == 0
    finally:
        for s in intruders.values():
            s.close()
        for b in (pursuer, update, plant):
            b.close()
        r.close()


def test_a_forged_end_or_estop_reaches_no_one(creds):
    """`end` on `event` only from nodes that write `event` (the plant) and the launchers; the
    e-stop only from the operator (`swerve stop`)."""
    d, _ = creds
    r = Router("pursuit", d)
    plant = r.node_bus("plant")
    referee = Bus("launcher", r.g.game, {"mode": "client", "connect": [r.ep],
                                         "tls": {"dir": str(d), "identity": r.g.start_on}})
    ends, estops = [], []
    plant.subscribe("event", ends.append)
    referee.subscribe("estop", estops.append)
    intruders = {n: r.client(n) for n in ("evader", "pursuer", "control-update", "monitor")}
    end = M.encode(M.GameEvent(M.stamp("launcher", 1), "end", {"by": "forged"}))
    try:
        time.sleep(0.3)
        for s in intruders.values():
            for _ in range(3):
                s.put(r.key("event"), end)
                s.put(r.key("**/estop"), end)
                s.put(r.key("estop"), end)
        time.sleep(0.5)
        assert (ends, estops) == ([], [])
        assert plant.stats["event"].received == referee.stats["estop"].received == 0
        op = r.client("operator")
        op.put(r.key("**/estop"), end)
        assert wait_until(lambda: len(estops) == 1, 5)
        op.close()
        referee.publish("event", lambda h: M.GameEvent(h, "end", {"by": "referee"}))
        assert wait_until(lambda: len(ends) == 1, 5)
    finally:
        for s in intruders.values():
            s.close()
        plant.close()
        referee.close()
        r.close()


def test_the_monitor_reads_everything_and_a_node_only_its_inputs(creds):
    d, _ = creds
    r = Router("pursuit", d)
    mon, evader = r.client("monitor"), r.client("evader")
    seen, stolen = [], []
    mon.declare_subscriber(r.key("**"), lambda s: seen.append(str(s.key_expr)))
    # the evader subscribes to `u`, which it does not read: nothing arrives
    evader.declare_subscriber(r.key("u"), lambda s: stolen.append(1))
    pursuer = r.node_bus("pursuer")
    try:
        time.sleep(0.3)
        for _ in range(5):
            pursuer.publish("u", lambda h: M.PursuerControl(h, 0.0, 1.0))
            time.sleep(0.02)
        assert wait_until(lambda: seen.count(r.key("u")) == 5, 5)
        time.sleep(0.2)
        assert stolen == []
        rep = mon.liveliness().get(r.key("**/alive/*"), timeout=2.0)
        assert r.key("alive/pursuer") in {str(x.ok.key_expr) for x in rep if x.ok}
    finally:
        pursuer.close()
        mon.close()
        evader.close()
        r.close()


def test_the_monitor_declares_its_own_tokens_only(creds):
    """The recorder and the viewer announce themselves (a launch waits for them); the monitor
    cannot pose as a node (a node's token is what the launch and the supervisor watch), nor
    put its own stats."""
    d, _ = creds
    r = Router("pursuit", d)
    mon = r.client("monitor")
    referee = Bus("launcher", r.g.game, {"mode": "client", "connect": [r.ep],
                                         "tls": {"dir": str(d), "identity": r.g.start_on}})
    stats = []
    referee.watch_stats(stats.append)
    tokens = [mon.liveliness().declare_token(r.key(k)) for k in (
        "alive/recorder", "alive/foxglove", "alive/pursuer", "robot/evader/alive/irobot",
        "alive/monitor")]
    try:
        assert wait_until(lambda: {"recorder", "foxglove"} <= set(referee.alive_scoped(0.3)), 5)
        mon.put(r.key("stats/monitor"), M.encode(M.GameEvent(M.stamp("monitor", 1), "stats",
                                                             {"name": "pursuer"})))
        time.sleep(0.5)
        assert referee.alive_scoped(0.5) == ["foxglove", "launcher", "recorder"]
        assert stats == []
    finally:
        for t in tokens:
            t.undeclare()
        mon.close()
        referee.close()
        r.close()


@pytest.mark.e2e
def test_an_unauthorised_identity_cannot_drive_the_robot(creds, tmp_path):
    """The real OI driver on the simulated robot's pty, a client of the secure router: drive
    commands of the pursuer's agent, of the other robot's driver and of the monitor never reach
    it (its `drive` counts stay 0) and the robot stands still; the evader's agent drives it."""
    from swerve.sim.oi.pty import RobotSim
    d, _ = creds
    r = Router("left-turn", d)
    sim = RobotSim("create2").start()
    cfg = {"game": r.g.game, "out": str(tmp_path), "bus": r.node_cfg("irobot-evader"),
           "params": {"port": sim.port, "model": "create2", "robot": "evader"}}
    (tmp_path / "irobot.config.json").write_text(json.dumps(cfg))
    p = subprocess.Popen([sys.executable, "-m", "swerve.services.service", "irobot", "--config",
                          str(tmp_path / "irobot.config.json")], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    monitor = r.client("monitor")
    states = []
    monitor.declare_subscriber(r.key("robot/evader/robot"), lambda s: states.append(1))
    intruders = [r.client(n) for n in ("lt-pursuer", "irobot-pursuer", "monitor",
                                       "world-evader")]
    agent = Bus("lt-evader", f"{r.g.game}/robot/evader", {
        k: v for k, v in r.node_cfg("lt-evader").items() if k != "declared"})
    try:
        assert wait_until(lambda: len(states) > 3, 60), p.stderr  # the driver is on the bus
        x0 = sim.pose()
        cmd = M.encode(M.DriveCommand(M.stamp("lt-evader", 1), 0.5, 0.0))
        for _ in range(20):
            for s in intruders:
                s.put(r.key("robot/evader/drive"), cmd)
            time.sleep(0.02)
        time.sleep(0.3)
        assert (sim.state.v_left, sim.state.v_right) == (0, 0)
        assert abs(sim.pose()[0] - x0[0]) < 1e-3 and abs(sim.pose()[1] - x0[1]) < 1e-3
        for _ in range(10):  # the evader's own agent: the robot drives
            agent.publish("drive", lambda h: M.DriveCommand(h, 0.2, 0.0))
            time.sleep(0.05)
        assert wait_until(lambda: sim.state.v_left == 200, 2)
        # the operator's e-stop (`swerve stop`'s key) reaches the driver: wheels stop, and
        # the agent's commands are refused from then on
        op = r.client("operator")
        op.put(r.key("**/estop"), M.encode(M.GameEvent(M.stamp("estop", 1), "end",
                                                        {"by": "estop", "reason": "test"})))
        assert wait_until(lambda: sim.state.v_left == 0, 1.0, period=0.002)
        for _ in range(3):
            agent.publish("drive", lambda h: M.DriveCommand(h, 0.2, 0.0))
            time.sleep(0.05)
        assert sim.state.v_left == 0
        op.close()
    finally:
        p.send_signal(signal.SIGTERM)
        rc = p.wait(timeout=15)
        for s in (*intruders, monitor):
            s.close()
        agent.close()
        sim.stop()
        r.close()
    assert rc == 0, p.stderr.read()[-2000:]
    stats = json.loads((tmp_path / "irobot-evader.json").read_text())
    assert stats["messages"]["drive"]["received"] == 13, stats["messages"]
    assert stats["messages"]["drive"]["rejected"] == 0
    assert stats["rejected"]["after_estop"] == 3 and stats["messages"]["estop"]["received"] == 1


# ---------------------------------------------------------------- launches

@pytest.mark.e2e
def test_a_secure_game_captures(creds, tmp_path):
    d, _ = creds
    p = subprocess.run([*CLI, "run", "--headless", "--no-figures", "--secure", str(d),
                        "--x0", "0", "3", "--time-limit", "60", "--out", str(tmp_path / "run")],
                       capture_output=True, text=True, timeout=400)
    assert p.returncode == 0, p.stderr[-2000:]
    rep = json.loads((tmp_path / "run" / "report.json").read_text())
    assert rep["captured"] is True and rep["capture_time_s"] < 60
    for topic in ("truth", "measurement", "u", "d", "estimate", "partition"):
        m = rep["messages"][topic]
        # (the last `u`/`d` may leave after the plant stopped listening)
        assert m["received"] >= 0.95 * m["sent"] > 0 and m["rejected"] == 0, (topic, m)
    bus = json.loads((tmp_path / "run" / "bus.json").read_text())["bus"]
    assert bus["tls"]["identity"] == "monitor" and bus["connect"][0].startswith("tls/")


@pytest.mark.e2e
def test_two_secure_machines_play_and_report(tmp_path):
    """Sec. 6.4's two computers (two launchers on loopback): router to router over mutual TLS,
    each with the graph's list; the control update's partitions and its stats cross."""
    from test_launch import two_launchers
    text = (DEPLOY / "two-computer.toml").read_text()
    ports = [free_port(), free_port()]
    text = text.replace("tcp/127.0.0.1:7447", f"tls/127.0.0.1:{ports[0]}").replace(
        "tcp/127.0.0.1:7448", f"tls/127.0.0.1:{ports[1]}").replace(
        "x0 = [2.0, 0.0]", "x0 = [0.0, 3.0]")
    graph = tmp_path / "g.toml"
    graph.write_text(text)
    d = tmp_path / "certs"
    assert swerve("certs", d, "--graph", graph).returncode == 0
    (rc_sim, out_sim, err_sim), (rc_upd, out_upd, err_upd) = two_launchers(
        tmp_path, "two-computer.toml", (), ("sim-host", "update-host"),
        extra=("--secure", str(d)), graphs=[graph, graph],
        per_machine={"sim-host": ("--record", str(tmp_path / "sim.mcap"))})
    assert rc_sim == 0, err_sim[-2000:]
    assert rc_upd == 0, err_upd[-2000:]
    rep = json.loads((tmp_path / "sim-host" / "report.json").read_text())
    assert rep["captured"] is True
    # sim-host's recorder, as the monitor, has every message of both machines
    from test_recording_run import nothing_lost
    from swerve.services.recording import read_recording
    nothing_lost(read_recording(tmp_path / "sim.mcap"), rep)
    cu = json.loads((tmp_path / "update-host" / "control-update.json").read_text())
    # from update-host, by its stats (report.json rounds ms to 3 decimals)
    assert rep["update_ms"]["n"] == cu["update_ms"]["n"] > 0
    assert rep["update_ms"]["p50"] == pytest.approx(cu["update_ms"]["p50"], abs=1e-3)
    assert rep["messages"]["partition"]["received"] > 0
    assert rep["machines"]["update-host"]["graph_hash"] == rep["machines"]["sim-host"][
        "graph_hash"]


def test_a_tls_endpoint_without_secure_is_one_line(tmp_path):
    graph = tmp_path / "g.toml"
    graph.write_text(SHIPPED["pursuit"].read_text().replace("tcp/127.0.0.1:7447",
                                                            f"tls/127.0.0.1:{free_port()}"))
    r = swerve("launch", graph, "--machine", "sim-host", "--out", tmp_path / "o")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "is a tls/ endpoint: give --secure DIR" in r.stderr


@pytest.mark.parametrize("what,match", [
    ("nothing", "no such folder"), ("no-node", "lacks plant.pem"), ("tcp", "needs tls/ endpoints")])
def test_a_secure_launch_checks_its_credentials_first(creds, tmp_path, what, match):
    d, _ = creds
    port = free_port()
    text = SHIPPED["pursuit"].read_text().replace(
        "tcp/127.0.0.1:7447", f"{'tcp' if what == 'tcp' else 'tls'}/127.0.0.1:{port}")
    graph = tmp_path / "g.toml"
    graph.write_text(text)
    folder = tmp_path / "nothing"
    if what == "no-node":
        folder.mkdir()
        for f in ("ca.pem", "sim-host.pem", "sim-host.key"):
            (folder / f).write_bytes((d / f).read_bytes())
    elif what == "tcp":
        folder = d
    r = swerve("launch", graph, "--machine", "sim-host", "--secure", folder,
               "--out", tmp_path / "o")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert match in r.stderr
    assert not (tmp_path / "o").exists()


# ---------------------------------------------------------------- a user's Zenoh JSON5

def _with_user_file(tmp_path, text: str) -> Path:
    (tmp_path / "site.json5").write_text(text)
    graph = tmp_path / "g.toml"
    graph.write_text(SHIPPED["pursuit"].read_text().replace(
        "[machines.sim-host]\n", '[machines.sim-host]\nzenoh_config = "site.json5"\n'))
    return graph


def test_a_users_json5_is_merged_under_and_swerves_keys_win(tmp_path):
    graph = _with_user_file(tmp_path, """{
      // the site's own settings (JSON5: comments, trailing commas)
      mode: "peer",
      listen: { endpoints: ["tcp/127.0.0.1:1"] },
      queries_default_timeout: 4321,
      transport: { link: { tx: { lease: 99999, keep_alive: 7 } } },
    }""")
    g = load_graph(graph)
    assert g.machines["sim-host"].zenoh_config == str((tmp_path / "site.json5").resolve())
    c = router_config(g, "sim-host", None)
    assert json.loads(c.get_json("queries_default_timeout")) == 4321  # the user's kept
    assert json.loads(c.get_json("transport/link/tx/keep_alive")) == 7
    assert json.loads(c.get_json("mode")) == "router"  # Swerve's win
    assert json.loads(c.get_json("listen/endpoints")) == ["tcp/127.0.0.1:7447"]
    assert json.loads(c.get_json("transport/link/tx/lease")) == 1000
    # `swerve run` keeps the machine's file on its rewritten graph
    assert on_this_machine(g, 5000).machines["sim-host"].zenoh_config == \
        g.machines["sim-host"].zenoh_config


@pytest.mark.parametrize("text,match", [
    (None, "no such Zenoh config file"),
    ("{ mode: ", "site.json5"),
    ('{ no_such_key: 1 }', "no_such_key"),
])
def test_a_missing_or_bad_users_json5_is_one_line_exit_2_at_load(tmp_path, text, match):
    graph = _with_user_file(tmp_path, text or "")
    if text is None:
        (tmp_path / "site.json5").unlink()
    r = swerve("launch", graph, "--machine", "sim-host", "--out", tmp_path / "o")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "machines.sim-host.zenoh_config" in r.stderr and match in r.stderr
    assert not (tmp_path / "o").exists()


def test_zenoh_config_must_be_a_file_name(tmp_path):
    from swerve.common.graph import GraphError
    graph = tmp_path / "g.toml"
    graph.write_text(SHIPPED["pursuit"].read_text().replace(
        "[machines.sim-host]\n", "[machines.sim-host]\nzenoh_config = 3\n"))
    with pytest.raises(GraphError, match="zenoh_config = 3 is not a file name"):
        load_graph(graph)


@pytest.mark.parametrize("tls,match", [
    ({"dir": "/nonexistent", "identity": "plant"}, "bus.tls.dir /nonexistent lacks ca.pem"),
    ({"dir": "/tmp"}, "is not {\"dir\": FOLDER, \"identity\": NAME}"),
])
def test_a_node_config_with_bad_credentials_is_one_line(tmp_path, tls, match):
    cfg = {"game": "t", "out": str(tmp_path), "params": {},
           "bus": {"mode": "client", "connect": ["tls/127.0.0.1:7447"], "tls": tls}}
    (tmp_path / "c.json").write_text(json.dumps(cfg))
    r = swerve("service", "evader", "--config", tmp_path / "c.json")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert match in r.stderr


@pytest.fixture
def no_monitor(creds, tmp_path):
    """A credentials folder with everything of the pursuit graph but the monitor's pair."""
    d, _ = creds
    out = tmp_path / "no-monitor"
    out.mkdir()
    for f in d.iterdir():
        if not f.name.startswith("monitor."):
            (out / f.name).write_bytes(f.read_bytes())
    return out


def test_record_or_foxglove_with_secure_needs_the_monitors_credentials(no_monitor, tmp_path):
    """Checked before any work: one line, exit 2, no run folder, no recording."""
    from helpers import run_cli
    for extra in (["--record", str(tmp_path / "r.mcap")], ["--foxglove"]):
        p = run_cli(["run", "--headless", "--secure", str(no_monitor),
                     "--out", str(tmp_path / "out"), *extra])
        assert p.returncode == 2, p.stderr
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and "lacks monitor.pem" in lines[0], lines
        assert not (tmp_path / "out").exists() and not (tmp_path / "r.mcap").exists()


@pytest.mark.parametrize("args,match", [
    (["echo", "truth", "--connect", "tls/127.0.0.1:7447"], "is a tls/ endpoint: give --secure"),
    (["echo", "truth", "--connect", "tcp/127.0.0.1:7447", "--secure", "{d}"],
     "--secure needs a tls/ endpoint"),
    (["topics", "--connect", "tls/127.0.0.1:7447", "--secure", "{d}"], "needs --game ID"),
    (["record", "{t}/r.mcap", "--connect", "tls/127.0.0.1:7447", "--secure", "{t}/none",
      "--game", "g"], "no such folder"),
    (["foxglove", "--connect", "tls/127.0.0.1:7447", "--secure", "{n}", "--game", "g"],
     "lacks monitor.pem"),
    (["echo", "u", "--run", "{t}/run"], "--run {t}/run: bus.json's tls.dir {n}: lacks "
     "monitor.pem"),
    (["topics", "--run", "{t}/plain", "--secure", "{d}"], "is not secure"),
    (["replay", "{t}/r.mcap", "--connect", "tls/127.0.0.1:7447"], "swerve replay publishes"),
    (["record", "{t}/r.mcap", "--run", "{t}/run", "--game", "a*"], "is not a game id"),
])
def test_a_bus_tool_checks_the_monitors_credentials_first(creds, no_monitor, tmp_path, args,
                                                          match):
    from helpers import run_cli
    d, _ = creds
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "bus.json").write_text(json.dumps({"game": "g", "bus": {
        "mode": "client", "connect": ["tls/127.0.0.1:7447"],
        "tls": {"dir": str(no_monitor), "identity": "monitor"}}}))
    (tmp_path / "plain").mkdir()
    (tmp_path / "plain" / "bus.json").write_text(json.dumps({"game": "g", "bus": {
        "mode": "client", "connect": ["tcp/127.0.0.1:7447"]}}))
    fill = dict(d=d, n=no_monitor, t=tmp_path)
    p = run_cli([a.format(**fill) for a in args])
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert match.format(**fill) in p.stderr
    assert not (tmp_path / "r.mcap").exists()


@pytest.mark.e2e
def test_a_monitor_of_another_ca_is_refused_by_the_router(creds):
    d, other = creds
    r = Router("pursuit", d)
    plant = r.node_bus("plant")  # a live service of the game
    try:
        for folder, code in ((other, 4), (d, 0)):
            p = swerve("echo", "**", "--connect", r.ep, "--secure", folder, "--game", r.g.game,
                       "--duration", "0.5")
            assert p.returncode == code, p.stderr
            if code:
                lines = p.stderr.strip().splitlines()
                assert len(lines) == 1 and "refused the monitor's certificate" in lines[0]
    finally:
        plant.close()
        r.close()
