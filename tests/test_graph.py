"""The launch graph's schema (common/graph) and loader (services/graph_loader): a bad graph is
one line naming the file and the key, exit 2, before any process starts; the bus refuses a
topic its node did not declare."""

from pathlib import Path

import pytest

from helpers import run_cli
from swerve.common.graph import LEFT_TURN, PURSUIT, GraphError
from swerve.services.graph_loader import SHIPPED, load_graph

DEPLOY = Path(__file__).resolve().parents[1] / "deploy"
TWO = (DEPLOY / "two-computer.toml").read_text()


def graph_with(tmp_path, old, new, base=TWO):
    assert old in base, old
    f = tmp_path / "g.toml"
    f.write_text(base.replace(old, new, 1))
    return f


@pytest.mark.parametrize("old,new,match", [
    # a typo in a key: named with the file and the nearest valid name
    ("vp = 2.0", "vpp = 2.0", r"g\.toml: unknown key game\.params\.'vpp'; did you mean 'vp'\?"),
    ('inputs = ["u", "d", "event"]', 'inputz = ["u", "d", "event"]',
     r"unknown key nodes\.plant\.'inputz'; did you mean 'inputs'\?"),
    ("update_pause = 0.0", "update_paus = 0.0", r"did you mean 'update_pause'\?"),
    ('[machines.sim-host]\nlisten', '[machines.sim-host]\nlisen', r"did you mean 'listen'\?"),
    # wrong types
    ("grid = 51", 'grid = "fifty"', r"game\.params\.grid = 'fifty' is not an integer"),
    ("grid = 51", "grid = 51.0", "is not an integer"),
    ('time_limit = 60.0', 'time_limit = "long"', "time_limit = 'long' is not a number"),
    ("x0 = [2.0, 0.0]", "x0 = [2.0]", r"x0 = \[2\.0\] is not a pair"),
    ('case = "iii"', 'case = "iv"', r"case = 'iv' is not one of i, ii, iii"),
    # out of range
    ("grid = 51", "grid = 1", r"grid = 1 is out of range \[5, 2001\]"),
    ("dT = 0.1", "dT = 0.0", r"dT = 0\.0 is out of range \(0, 10\]"),
    ("time_limit = 60.0", "time_limit = 1e9", "out of range"),
    ("update_pause = 0.0", "update_pause = -1.0", r"nodes\.control-update\.update_pause = -1\.0"),
    ("ve = 1.0", "ve = 2.5", "ve = 2.5 must be below vp = 2"),
    ("update_pause = 0.0", "update_pause = 0.0\nve_hat_max = 2.0",
     r"nodes\.control-update\.ve_hat_max = 2 must be below vp = 2"),
    ("update_pause = 0.0", "update_pause = 0.0\nve_hat_max = 0.0", r"ve_hat_max = 0\.0 is out of range"),
    ("ahead_window = 0.1", "ahead_window = -0.1",
     r"nodes\.control-update\.ahead_window = -0\.1 is out of range"),
    ("[machines.sim-host]\nlisten", "[machines.sim-host]\nrt_priority = 200\nlisten",
     r"machines\.sim-host\.rt_priority = 200 is out of range \[0, 99\]"),
    ("[machines.sim-host]\nlisten", '[machines.sim-host]\nrt_priority = "high"\nlisten',
     r"machines\.sim-host\.rt_priority = 'high' is not an integer"),
    # topics: an undeclared one, a missing one, an input nobody produces
    ('outputs = ["estimate", "u"]', 'outputs = ["estimate", "u", "partition"]',
     r"nodes\.pursuer\.outputs has undeclared topic 'partition'"),
    ('inputs = ["measurement", "partition", "truth", "event"]',
     'inputs = ["measurement", "partition", "event"]',
     r"nodes\.pursuer\.inputs lacks 'truth': node pursuer reads it"),
    # structure
    ('machine = "update-host"', 'machine = "nowhere"', "unknown machine 'nowhere'"),
    ('start_on = "sim-host"', 'start_on = "elsewhere"', "start_on = 'elsewhere' is not a machine"),
    ('name = "evader"', 'name = "evade"', r"unknown pursuit node 'evade'; did you mean 'evader'\?"),
])
def test_bad_graph_is_an_error_naming_the_key(tmp_path, old, new, match):
    with pytest.raises(GraphError, match=match):
        load_graph(graph_with(tmp_path, old, new))


def test_an_input_no_node_produces(tmp_path):
    """Without the evader node, the plant's input `d` is written by nobody."""
    text = TWO[:TWO.index('[[nodes]]\nname = "evader"')] + TWO[TWO.index(
        '[[nodes]]\nname = "control-update"'):]
    with pytest.raises(GraphError, match="input 'd' of node plant is produced by no node"):
        load_graph(graph_with(tmp_path, "[game]", "[game]", text))


def test_shipped_graphs_declare_every_topic_and_default():
    """One default per parameter: the shipped graphs set only what their schema defaults to
    (a changed default is a change of the schema, not of five files)."""
    for path in (*SHIPPED.values(), DEPLOY / "two-computer.toml",
                 DEPLOY / "left-turn-two-robots.toml", DEPLOY / "left-turn-hil.toml"):
        g = load_graph(path)
        schema = PURSUIT if g.scenario == "pursuit" else LEFT_TURN
        for spec in schema.params:
            assert g.params[spec.name] == spec.default, (path, spec.name)
        for n in g.nodes:
            kind, robot = schema.kind_of(n.name)
            assert (n.inputs, n.outputs) == kind.topics(robot)


def test_run_overrides_are_checked():
    g = load_graph(SHIPPED["pursuit"], {"grid": 101, "x0": [3.0, 1.0]})
    assert g.params["grid"] == 101 and g.params["x0"] == [3.0, 1.0]
    assert g.node_params(g.node("control-update"))["update_pause"] == 0.0  # issue 10 item 7
    g = load_graph(SHIPPED["pursuit"], node_overrides={"control-update": {"update_pause": 0.1}})
    assert g.node("control-update").params["update_pause"] == 0.1
    with pytest.raises(GraphError, match="seed = -1 is out of range"):
        load_graph(SHIPPED["pursuit"], {"seed": -1})
    with pytest.raises(GraphError, match="speedup = 40.0 is out of range"):
        load_graph(SHIPPED["left-turn"], {"speedup": 40.0})


@pytest.mark.parametrize("old,new,key", [
    ("vp = 2.0", "vpp = 2.0", "vpp"), ("grid = 51", 'grid = "fifty"', "grid"),
    ("grid = 51", "grid = 0", "grid"),
    ('outputs = ["partition"]', 'outputs = ["partition", "u"]', "'u'")])
@pytest.mark.parametrize("cmd", [["launch", "--machine", "sim-host"], ["run", "--headless"]])
def test_bad_graph_on_the_command_line_is_one_line_exit_2(tmp_path, old, new, key, cmd):
    bad = graph_with(tmp_path, old, new)
    args = [cmd[0], str(bad), *cmd[1:]] if cmd[0] == "launch" else [*cmd, "--graph", str(bad)]
    p = run_cli([*args, "--out", str(tmp_path / "out")])  # in-process: parsing only
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and key in lines[0], p.stderr
    assert not (tmp_path / "out").exists()  # nothing started, nothing written


def test_the_bus_refuses_an_undeclared_topic():
    from swerve.common import messages as M
    from swerve.services.bus import Bus, UndeclaredTopic
    from swerve.services.supervisor import free_port

    cfg = {"mode": "peer", "listen": [f"tcp/127.0.0.1:{free_port()}"],
           "declared": {"game": "t", "inputs": ["estimate", "event"], "outputs": ["partition"]}}
    bus = Bus("control-update", "t", cfg)
    try:
        bus.subscribe("estimate", lambda m: None)  # declared
        with pytest.raises(UndeclaredTopic, match="subscribes to 'swerve/t/truth'"):
            bus.subscribe("truth", lambda m: None)
        with pytest.raises(UndeclaredTopic, match="publishes on 'swerve/t/u'"):
            bus.publish("u", lambda h: M.PursuerControl(h, 0.0, 0.0))
    finally:
        bus.close()
    # a scoped node (a robot's driver) declares its topics under the game's root
    cfg["declared"] = {"game": "t", "inputs": ["robot/r1/drive"], "outputs": ["robot/r1/robot"]}
    bus = Bus("irobot", "t/robot/r1", cfg)
    try:
        bus.subscribe("drive", lambda m: None)
        with pytest.raises(UndeclaredTopic):
            bus.subscribe("ranges", lambda m: None)
    finally:
        bus.close()


def test_run_plays_a_graph_on_this_machine():
    """`swerve run`: the start machine alone, on the given loopback port, under a fresh game
    id, every node on it; the rest of the graph as it was."""
    from swerve.services.graph_loader import on_this_machine

    g = load_graph(DEPLOY / "two-computer.toml")
    h = on_this_machine(g, 40001)
    assert list(h.machines) == ["sim-host"]
    assert h.machines["sim-host"].listen == ("tcp/127.0.0.1:40001",)
    assert h.machines["sim-host"].connect == ()
    assert {n.machine for n in h.nodes} == {"sim-host"}
    assert h.game != g.game and h.game.startswith(g.game)
    assert on_this_machine(g, 40001, "other").game == "other"
    assert [n.name for n in h.nodes] == [n.name for n in g.nodes] and h.params == g.params


def test_the_drivers_parameters_are_in_the_schema(tmp_path):
    """Issue 9 leftover: the irobot node's parameters have their type, range and default in
    common/graph (one place); a graph may set them; a typo or a bad value is refused."""
    from swerve.common.graph import IROBOT_MODELS
    from swerve.hw.oi_packets import Model
    from swerve.services.service_config import ConfigError, check_config

    assert set(IROBOT_MODELS) == {m.value for m in Model}
    lt = (DEPLOY / "left-turn.toml").read_text()
    assert '[[nodes]]\nname = "irobot-evader"' in lt
    g = graph_with(tmp_path, '[[nodes]]\nname = "irobot-evader"\nmachine = "local"\n',
                   '[[nodes]]\nname = "irobot-evader"\nmachine = "local"\n'
                   'reconnect_s = 2.5\nguard_s = 0.0\n', base=lt)
    node = load_graph(g).node("irobot-evader")
    assert node.params["reconnect_s"] == 2.5 and node.params["guard_s"] == 0.0
    assert node.params["state_period"] == 0.05 and node.params["watchdog_s"] is None
    for bad, key in (("guard_s = 99.0", "guard_s"), ("gaurd_s = 1.0", "guard_s"),
                     ('mode = "turbo"', "mode")):
        g = graph_with(tmp_path, '[[nodes]]\nname = "irobot-evader"\nmachine = "local"\n',
                       f'[[nodes]]\nname = "irobot-evader"\nmachine = "local"\n{bad}\n',
                       base=lt)
        with pytest.raises(GraphError, match=key):
            load_graph(g)
    # a config of `swerve service irobot` gets the schema's defaults, and its checks
    cfg = {"game": "g", "bus": {"mode": "peer"}, "out": str(tmp_path),
           "params": {"port": "/dev/null", "model": "create2"}}
    p = check_config("irobot", cfg, "c.json")["params"]
    assert p["reconnect_s"] == 10.0 and p["guard_s"] == 1.0 and p["mode"] == "safe"
    assert p["robot"] == "robot0"
    for key, value in (("state_period", 0.0), ("model", "roomba9000"), ("reconnect_s", -1)):
        bad = {**cfg, "params": {"port": "/dev/null", "model": "create2", key: value}}
        with pytest.raises(ConfigError, match=key):
            check_config("irobot", bad, "c.json")


def test_a_hardware_graph_names_its_real_devices(tmp_path):
    """deploy/left-turn-hil.toml: a robot without a world node is real, its drivers' ports and
    model are typed node parameters; a simulated one's drivers take its world's ptys."""
    hil = DEPLOY / "left-turn-hil.toml"
    g = load_graph(hil)
    names = {n.name for n in g.nodes}
    assert "world-evader" in names and "world-pursuer" not in names
    pursuer = g.node("irobot-pursuer").params
    assert pursuer["port"] == "/dev/ttyUSB0" and pursuer["model"] == "create"
    assert g.node("cricket-pursuer").params["port"] == "/dev/ttyUSB1"
    assert g.node("irobot-evader").params["port"] is None  # its world's pty
    text = hil.read_text()
    for old, new, match in [
        ('port = "/dev/ttyUSB0"', "", r"nodes\.irobot-pursuer\.port is missing: no world-pursuer"),
        ('port = "/dev/ttyUSB1"', "", r"nodes\.cricket-pursuer\.port is missing"),
        ('port = "/dev/ttyUSB0"', "port = 7", "irobot-pursuer.port = 7 is not a string"),
        ('model = "create"                 # roomba500', 'model = "roomba560"  #',
         "model = 'roomba560' is not one of create, roomba500, create2"),
        ('# beacons = [', 'beacons = "1" # [', r"beacons = '1' is not a non-empty list"),
        ('name = "irobot-evader"\nmachine = "lab"',
         'name = "irobot-evader"\nmachine = "lab"\nport = "/dev/ttyS0"',
         r"irobot-evader\.port = '/dev/ttyS0', but robot evader is simulated by world-evader"),
        ('name = "cricket-evader"\nmachine = "lab"',
         'name = "cricket-evader"\nmachine = "lab"\nbeacons = ["1"]',
         r"cricket-evader\.beacons is for a real listener"),
    ]:
        with pytest.raises(GraphError, match=match):
            load_graph(graph_with(tmp_path, old, new, text))
    # both robots real: no world node at all
    both = text.split('[[nodes]]\nname = "world-evader"')[0] + "[[nodes]]" + text.split(
        'outputs = ["world", "event"]\n\n[[nodes]]', 1)[1]
    both = both.replace('name = "irobot-evader"\nmachine = "lab"',
                        'name = "irobot-evader"\nmachine = "lab"\nport = "/dev/ttyUSB2"').replace(
        'name = "cricket-evader"\nmachine = "lab"',
        'name = "cricket-evader"\nmachine = "lab"\nport = "/dev/ttyUSB3"')
    g = load_graph(graph_with(tmp_path, "[game]", "[game]", both))
    assert not any(n.service == "world" for n in g.nodes)
    assert g.node("cricket-evader").params["port"] == "/dev/ttyUSB3"


def test_the_estop_is_an_input_the_operator_produces():
    """The drivers read `robot/<name>/estop`, which no node writes: `swerve stop` does."""
    g = load_graph(SHIPPED["left-turn"])
    assert "robot/evader/estop" in g.node("irobot-evader").inputs
