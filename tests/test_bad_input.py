"""Issue 17 item 5: every bad command line, of every subcommand, is one line on stderr and exit
code 2, before anything starts -- no traceback, no process left running, nothing written.

Each case runs as a real process (forked from tests/cli_forkserver.py, which has the CLI
imported already, so ~200 cases take seconds), in a fresh empty folder, with the inputs it
needs in a shared folder of fixtures ({F}; {C} is the case's own folder). A case passes when
  - the exit code is the expected one (2 unless said otherwise) within the time bound,
  - stderr is one line, `swerve: error: ...`, naming what was wrong (`must`, when given),
  - the case folder holds nothing new (no runs/, no --out created) and {F} is unchanged,
  - no process it started is still running.
"""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

# every case is a real process (forked): the e2e tier (`make test` runs it; ~20 s); the fast
# tier checks the same one-line rule in-process (tests/test_cli*.py, test_graph, test_games_*).
# `batch`: no live game -- each process refuses and exits -- so make test's first phase runs
# it beside the unit tests on two workers (tests/conftest.py)
pytestmark = [pytest.mark.e2e, pytest.mark.batch]

HERE = Path(__file__).resolve().parent
TIMEOUT_S = 8.0  # a refusal takes well under a second; this bounds today's non-refusals

# ------------------------------------------------------------------------------ fixtures

PURSUIT_GRAPH = """\
[game]
id = "hc"
start_on = "sim-host"

[game.params]
vp = 2.0
ve = 1.0
r = 1.0
l = 0.75
x0 = [2.0, 0.0]
grid = 51
seed = 0
time_limit = 60.0

[machines.sim-host]
listen = ["tcp/127.0.0.1:7447"]
connect = []

[[nodes]]
name = "plant"
machine = "sim-host"

[[nodes]]
name = "pursuer"
machine = "sim-host"

[[nodes]]
name = "evader"
machine = "sim-host"

[[nodes]]
name = "control-update"
machine = "sim-host"
"""

LEFT_TURN_GRAPH = """\
[game]
id = "leftturn"
scenario = "left-turn"
start_on = "evader-pc"

[game.params]
seed = 0
speedup = 1.0

[machines.evader-pc]
listen = ["tcp/127.0.0.1:7451"]
connect = []

[machines.pursuer-pc]
listen = ["tcp/127.0.0.1:7452"]
connect = ["tcp/127.0.0.1:7451"]

[[nodes]]
name = "world-evader"
machine = "evader-pc"

[[nodes]]
name = "irobot-evader"
machine = "evader-pc"

[[nodes]]
name = "cricket-evader"
machine = "evader-pc"

[[nodes]]
name = "lt-evader"
machine = "evader-pc"

[[nodes]]
name = "world-pursuer"
machine = "pursuer-pc"

[[nodes]]
name = "irobot-pursuer"
machine = "pursuer-pc"

[[nodes]]
name = "cricket-pursuer"
machine = "pursuer-pc"

[[nodes]]
name = "lt-pursuer"
machine = "pursuer-pc"
"""


WORLD_PURSUER = '[[nodes]]\nname = "world-pursuer"\nmachine = "pursuer-pc"\n\n'


def _sub(text: str, old: str, new: str) -> str:
    assert old in text, old  # a mutation that does not apply would test the good graph
    return text.replace(old, new, 1)


# name -> graph text (str) or raw bytes
GRAPHS: dict[str, str | bytes] = {
    "good": PURSUIT_GRAPH,
    "lt_good": LEFT_TURN_GRAPH,
    "bad_utf8": b"\xff\xfe[game]\nid = \"hc\"\n",
    "not_toml": "[game\nid = ",
    "empty": "",
    "game_not_table": "game = 5\n[machines.sim-host]" + PURSUIT_GRAPH.split(
        "[machines.sim-host]", 1)[1],
    "nodes_table": _sub(PURSUIT_GRAPH, '[[nodes]]\nname = "plant"', '[nodes]\nname = "plant"'
                        ).split('[[nodes]]\nname = "pursuer"')[0],
    "no_machines": _sub(PURSUIT_GRAPH, '[machines.sim-host]\nlisten = ["tcp/127.0.0.1:7447"]\n'
                        'connect = []\n', ''),
    "params_list": _sub(_sub(PURSUIT_GRAPH, "[game.params]\n", ""), 'start_on = "sim-host"\n',
                        'start_on = "sim-host"\nparams = [1, 2]\n'),
    "grid1": _sub(PURSUIT_GRAPH, "grid = 51", "grid = 1"),
    "grid_huge": _sub(PURSUIT_GRAPH, "grid = 51", "grid = 1000000"),
    "grid_str": _sub(PURSUIT_GRAPH, "grid = 51", 'grid = "fifty"'),
    "grid_float": _sub(PURSUIT_GRAPH, "grid = 51", "grid = 51.5"),
    "time_long": _sub(PURSUIT_GRAPH, "time_limit = 60.0", 'time_limit = "long"'),
    "time_neg": _sub(PURSUIT_GRAPH, "time_limit = 60.0", "time_limit = -1.0"),
    "vpp": _sub(PURSUIT_GRAPH, "vp = 2.0", "vpp = 2.0"),
    "ve_ge_vp": _sub(PURSUIT_GRAPH, "ve = 1.0", "ve = 2.5"),
    "ve_eq_vp": _sub(PURSUIT_GRAPH, "ve = 1.0", "ve = 2.0"),
    "vp_zero": _sub(PURSUIT_GRAPH, "vp = 2.0", "vp = 0.0"),
    "r_nan": _sub(PURSUIT_GRAPH, "r = 1.0", "r = nan"),
    "l_inf": _sub(PURSUIT_GRAPH, "l = 0.75", "l = inf"),
    "x0_nan": _sub(PURSUIT_GRAPH, "x0 = [2.0, 0.0]", "x0 = [nan, 0.0]"),
    "x0_short": _sub(PURSUIT_GRAPH, "x0 = [2.0, 0.0]", "x0 = [2.0]"),
    "x0_str": _sub(PURSUIT_GRAPH, "x0 = [2.0, 0.0]", 'x0 = "2 0"'),
    "seed_neg": _sub(PURSUIT_GRAPH, "seed = 0", "seed = -1"),
    "seed_str": _sub(PURSUIT_GRAPH, "seed = 0", 'seed = "one"'),
    "dT_zero": _sub(PURSUIT_GRAPH, "seed = 0", "seed = 0\ndT = 0.0"),
    "case_bad": _sub(PURSUIT_GRAPH, "seed = 0", 'seed = 0\ncase = "iv"'),
    "bound_neg": _sub(PURSUIT_GRAPH, "seed = 0", "seed = 0\nbound = -10.0"),
    "inputz": _sub(PURSUIT_GRAPH, 'name = "plant"\nmachine = "sim-host"',
                   'name = "plant"\nmachine = "sim-host"\ninputz = ["u"]'),
    "unknown_node": _sub(PURSUIT_GRAPH, 'name = "plant"', 'name = "plannt"'),
    "dup_node": _sub(PURSUIT_GRAPH, 'name = "evader"', 'name = "plant"'),
    "missing_node": PURSUIT_GRAPH.split('[[nodes]]\nname = "control-update"')[0],
    "undeclared_topic": _sub(PURSUIT_GRAPH, 'name = "evader"\nmachine = "sim-host"',
                             'name = "evader"\nmachine = "sim-host"\n'
                             'outputs = ["d", "secret"]'),
    "unknown_machine": _sub(PURSUIT_GRAPH, 'name = "evader"\nmachine = "sim-host"',
                            'name = "evader"\nmachine = "nowhere"'),
    "start_on_bad": _sub(PURSUIT_GRAPH, 'start_on = "sim-host"', 'start_on = "nowhere"'),
    "id_empty": _sub(PURSUIT_GRAPH, 'id = "hc"', 'id = ""'),
    "scenario_bad": _sub(PURSUIT_GRAPH, 'id = "hc"', 'id = "hc"\nscenario = "chess"'),
    "listen_bad": _sub(PURSUIT_GRAPH, '"tcp/127.0.0.1:7447"', '"nonsense"'),
    "listen_port": _sub(PURSUIT_GRAPH, '"tcp/127.0.0.1:7447"', '"tcp/127.0.0.1:99999"'),
    "listen_str": _sub(PURSUIT_GRAPH, '["tcp/127.0.0.1:7447"]', '"tcp/127.0.0.1:7447"'),
    "listen_none": _sub(PURSUIT_GRAPH, '["tcp/127.0.0.1:7447"]', '[]'),
    "connect_bad": _sub(PURSUIT_GRAPH, "connect = []", 'connect = ["udp/:"]'),
    "node_param_bad": _sub(PURSUIT_GRAPH, 'name = "plant"\nmachine = "sim-host"',
                           'name = "plant"\nmachine = "sim-host"\nsubsteps = 0'),
    "node_param_unknown": _sub(PURSUIT_GRAPH, 'name = "plant"\nmachine = "sim-host"',
                               'name = "plant"\nmachine = "sim-host"\nfoo = 1'),
    "lt_speedup": _sub(LEFT_TURN_GRAPH, "speedup = 1.0", "speedup = 20.0"),
    "lt_speedup_str": _sub(LEFT_TURN_GRAPH, "speedup = 1.0", 'speedup = "fast"'),
    "lt_turn": _sub(LEFT_TURN_GRAPH, "speedup = 1.0", "speedup = 1.0\nturn_x1 = 9.0"),
    "lt_seed": _sub(LEFT_TURN_GRAPH, "seed = 0", "seed = -1"),
    "lt_clearance": _sub(LEFT_TURN_GRAPH, "speedup = 1.0", "speedup = 1.0\nclearance = -1.0"),
    "lt_split": _sub(LEFT_TURN_GRAPH, 'name = "irobot-evader"\nmachine = "evader-pc"',
                     'name = "irobot-evader"\nmachine = "pursuer-pc"'),
    "lt_unknown_node": _sub(LEFT_TURN_GRAPH, 'name = "lt-evader"', 'name = "lt-evader2"'),
    "lt_pursuit_param": _sub(LEFT_TURN_GRAPH, "seed = 0", "seed = 0\ngrid = 51"),
    # hardware graphs: a simulated robot's drivers take its world's ptys, a real one's need
    # ports; a model is one of three; a port that does not exist is refused before any start
    "lt_port_on_sim": _sub(LEFT_TURN_GRAPH, 'name = "irobot-evader"\nmachine = "evader-pc"',
                           'name = "irobot-evader"\nmachine = "evader-pc"\nport = "/dev/x"'),
    "lt_no_port": _sub(LEFT_TURN_GRAPH, WORLD_PURSUER, ""),
    "lt_model": _sub(LEFT_TURN_GRAPH, 'name = "irobot-evader"\nmachine = "evader-pc"',
                     'name = "irobot-evader"\nmachine = "evader-pc"\nmodel = "roomba560"'),
    "lt_beacons_sim": _sub(LEFT_TURN_GRAPH, 'name = "cricket-evader"\nmachine = "evader-pc"',
                           'name = "cricket-evader"\nmachine = "evader-pc"\nbeacons = ["1"]'),
    "lt_beacons_str": _sub(LEFT_TURN_GRAPH, 'name = "cricket-evader"\nmachine = "evader-pc"',
                           'name = "cricket-evader"\nmachine = "evader-pc"\nbeacons = "1"'),
    "lt_two_worlds": LEFT_TURN_GRAPH + '\n[[nodes]]\nname = "world-evader"\nmachine = "evader-pc"\n',
    "lt_hil_no_device": _sub(_sub(_sub(
        LEFT_TURN_GRAPH, WORLD_PURSUER, ""),
        'name = "irobot-pursuer"\nmachine = "pursuer-pc"\n',
        'name = "irobot-pursuer"\nmachine = "pursuer-pc"\nport = "/dev/ttyNOPE0"\n'),
        'name = "cricket-pursuer"\nmachine = "pursuer-pc"\n',
        'name = "cricket-pursuer"\nmachine = "pursuer-pc"\nport = "/dev/ttyNOPE1"\n'),
}

GOOD_PARAMS = {"vp": 2.0, "ve": 1.0, "r": 1.0, "l": 0.75, "x0": [2.0, 0.0], "seed": 0,
               "grid": 51, "bound": 10.0, "case": "iii", "dT": 0.1, "zeta": 0.3,
               "time_limit": 60.0, "evader_grid": 101, "cache": "~/.cache/swerve"}


def _config(**change) -> dict:
    cfg = {"game": "g", "bus": {"mode": "client", "connect": ["tcp/127.0.0.1:9"]},
           "params": dict(GOOD_PARAMS), "out": "{C}"}
    for key, value in change.items():
        if key.startswith("p_"):
            if value is None:
                del cfg["params"][key[2:]]
            else:
                cfg["params"][key[2:]] = value
        elif key.startswith("b_"):
            cfg["bus"][key[2:]] = value
        elif value is None:
            del cfg[key]
        else:
            cfg[key] = value
    return cfg


# name -> service config (dict: JSON-encoded; str: written as is)
CONFIGS: dict[str, dict | str] = {
    "not_json": "{game: g",
    "list": "[1, 2]",
    "no_game": _config(game=None),
    "no_bus": _config(bus=None),
    "no_params": _config(params=None),
    "game_int": _config(game=5),
    "bus_str": _config(bus="client"),
    "bus_mode": _config(b_mode="bogus"),
    "bus_connect_str": _config(b_connect="tcp/127.0.0.1:9"),
    "bus_connect_bad": _config(b_connect=["nonsense"]),
    "params_list": _config(params=[1]),
    "vp_str": _config(p_vp="two"),
    "vp_neg": _config(p_vp=-2.0),
    "ve_ge_vp": _config(p_ve=3.0),
    "grid1": _config(p_grid=1),
    "grid_float": _config(p_grid=51.5),
    "dT_neg": _config(p_dT=-1.0),
    "x0_str": _config(p_x0="a"),
    "x0_nan": '{"game": "g", "bus": {"mode": "client", "connect": ["tcp/127.0.0.1:9"]}, '
              '"params": ' + json.dumps(GOOD_PARAMS).replace("[2.0, 0.0]", "[NaN, 0.0]") +
              ', "out": "{C}"}',
    "vpp": _config(p_vpp=2.0),
    "seed_neg": _config(p_seed=-1),
    "out_missing": _config(out="{F}/no/such/dir"),
    "out_file": _config(out="{F}/afile"),
    "irobot_model": _config(params={"port": "{F}/afile", "model": "bogus", "robot": "r0"}),
    "irobot_noport": _config(params={"model": "create2", "robot": "r0"}),
    "irobot_watchdog": _config(params={"port": "{F}/afile", "model": "create2", "robot": "r0",
                                       "watchdog_s": -1.0}),
    "lt_speedup": _config(params={**GOOD_PARAMS, "speedup": 50.0}),
}


@pytest.fixture(scope="module")
def fixtures(tmp_path_factory) -> Path:
    f = tmp_path_factory.mktemp("inputs")
    (f / "full").mkdir()
    (f / "full" / "report.json").write_text('{"captured": true, "capture_time_s": 11.0}')
    (f / "empty").mkdir()
    (f / "afile").write_text("not a folder, not an npz, not a graph\n")
    (f / "badbus").mkdir()
    (f / "badbus" / "bus.json").write_text("{not json")
    for name, text in GRAPHS.items():
        path = f / f"{name}.toml"
        if isinstance(text, bytes):
            path.write_bytes(text)
        else:
            path.write_text(text)
    for name, cfg in CONFIGS.items():
        text = cfg if isinstance(cfg, str) else json.dumps(cfg)
        (f / f"cfg_{name}.json").write_text(text.replace("{F}", str(f)))
    np.savez(f / "nokeys.npz", a=np.zeros(3))
    np.savez(f / "v1d.npz", x1=np.zeros(3), x2=np.zeros(3), V=np.zeros(3),
             params=json.dumps({"vp": 2.0}))
    np.savez(f / "badparams.npz", x1=np.zeros(3), x2=np.zeros(3), V=np.zeros((3, 3)),
             params="{not json")
    np.savez(f / "labels_noparams.npz", x1=np.zeros(3), x2=np.zeros(3),
             labels=np.zeros((3, 3), dtype=np.int8))
    (f / "truncated.npz").write_bytes((f / "nokeys.npz").read_bytes()[:40])
    return f


# ------------------------------------------------------------------------------ the table
# (command line, expected exit code, text the error must contain or None)
G = "{F}/%s.toml"
CASES: list[tuple[str, int, str | None]] = [
    # no command / unknown command
    ("", 2, None),
    ("frobnicate", 2, "frobnicate"),
    ("--bogus", 2, "bogus"),
    ("solve", 2, None),
    ("solve what --out {C}/x.npz", 2, "what"),
    ("run --bogus", 2, "bogus"),
]

# solve hji / solve partition
for what in ("hji", "partition"):
    out = " --out {C}/x.npz"
    CASES += [(f"solve {what} {arg}{out}", 2, must) for arg, must in [
        ("--vp -2", "vp"), ("--vp 0", "vp"), ("--vp nan", "vp"), ("--vp inf", "vp"),
        ("--vp two", "vp"), ("--vp 1e308", "vp"),
        ("--r 0", "r"), ("--r -1", "r"), ("--r inf", "r"),
        ("--l 0", "l"), ("--l nan", "l"),
        ("--grid 1", "grid"), ("--grid 1000000", "grid"), ("--grid 2.5", "grid"),
        ("--grid zero", "grid"),
        ("--bound 0", "bound"), ("--bound -5", "bound"), ("--bound nan", "bound"),
        ("--n-u 0", "n-u"), ("--n-d 0", "n-d"), ("--n-d -3", "n-d"),
        ("--repeat 0", "repeat"), ("--repeat 100000000", "repeat"),
        ("--frob 1", "frob"),
    ]]
    CASES += [
        (f"solve {what}", 2, "out"),
        (f"solve {what} --out /no/such/dir/x.npz", 2, "/no/such/dir"),
        (f"solve {what} --out {{F}}/afile/x.npz", 2, "afile"),
        (f"solve {what} --out {{F}}/full", 2, "full"),  # a folder: was written as full.npz
        (f"solve {what} --out /proc/swerve.npz", 2, "/proc"),
    ]
CASES += [(f"solve hji {arg} --out {{C}}/x.npz", 2, must) for arg, must in [
    ("--ve -1", "ve"), ("--ve nan", "ve"), ("--ve 3", "ve"), ("--ve 2", "ve"),
    ("--method bogus", "method"), ("--ve-hat 1", "ve-hat"),
]]
CASES += [(f"solve partition {arg} --out {{C}}/x.npz", 2, must) for arg, must in [
    ("--ve-hat nan", "ve-hat"), ("--ve-hat -1", "ve-hat"), ("--ve-hat 5", "ve-hat"),
    ("--method fmsl", "method"), ("--ve 1", "ve"),
]]

# run (the pursuit game)
CASES += [(f"run --headless {arg}", 2, must) for arg, must in [
    ("--x0 nan 0", "x0"), ("--x0 0 inf", "x0"), ("--x0 1", "x0"), ("--x0 a b", "x0"),
    ("--x0 1e6 0", "x0"),
    ("--grid 1", "grid"), ("--grid 1000000", "grid"), ("--grid 0", "grid"),
    ("--grid -5", "grid"), ("--grid 2.5", "grid"), ("--grid fifty", "grid"),
    ("--seed -1", "seed"), ("--seed abc", "seed"), ("--seed 1.5", "seed"),
    ("--seed 99999999999999999999", "seed"),
    ("--case iv", "case"),
    ("--update-pause -1", "update_pause"), ("--update-pause nan", "update_pause"),
    ("--time-limit 0", "time"), ("--time-limit -1", "time"), ("--time-limit nan", "time"),
    ("--time-limit inf", "time"), ("--time-limit 5000", "time"), ("--time-limit long", "time"),
    ("--speedup 2", "speedup"), ("--turn-x1 5", "turn-x1"),
    ("--scenario bogus", "scenario"),
    ("--out {F}/full", "full"), ("--out {F}/afile", "afile"), ("--out {F}/afile/sub", "afile"),
    ("--out /proc/swerve-run", "/proc"),
    ("--graph /no/such.toml", "/no/such.toml"), ("--graph {F}/full", "full"),
    ("--graph {F}/lt_good.toml --scenario pursuit", "scenario"),
    ("--graph {F}/good.toml --speedup 2", "speedup"),
    ("--graph {F}/good.toml --grid 1", "grid"),
    ("--graph {F}/good.toml --out {F}/full", "full"),
]]
CASES += [(f"run --headless --graph {G % name}", 2, must) for name, must in [
    ("bad_utf8", "bad_utf8"), ("not_toml", "not_toml"), ("grid1", "grid"),
    ("time_long", "time_limit"), ("vpp", "vpp"), ("ve_ge_vp", "ve"), ("x0_nan", "x0"),
    ("undeclared_topic", "secret"), ("listen_bad", "nonsense"), ("lt_speedup", "speedup"),
]]

# run --scenario left-turn
CASES += [(f"run --headless --scenario left-turn {arg}", 2, must) for arg, must in [
    ("--speedup 0", "speedup"), ("--speedup -1", "speedup"), ("--speedup 13", "speedup"),
    ("--speedup nan", "speedup"), ("--speedup inf", "speedup"), ("--speedup fast", "speedup"),
    ("--turn-x1 0.1", "turn-x1"), ("--turn-x1 6", "turn-x1"), ("--turn-x1 nan", "turn-x1"),
    ("--seed -1", "seed"), ("--seed x", "seed"),
    ("--x0 1 1", "x0"), ("--grid 51", "grid"), ("--case i", "case"),
    ("--time-limit 10", "time-limit"),
    ("--out {F}/full", "full"), ("--out /proc/swerve-lt", "/proc"),
]]

# launch GRAPH --machine NAME
CASES += [
    ("launch", 2, None),
    (f"launch {G % 'good'}", 2, "machine"),
    (f"launch {G % 'good'} --machine nowhere", 2, "nowhere"),
    ("launch /no/such.toml --machine sim-host", 2, "/no/such.toml"),
    ("launch {F}/full --machine sim-host", 2, "full"),
    (f"launch {G % 'good'} --machine sim-host --out {{F}}/full", 2, "full"),
    (f"launch {G % 'good'} --machine sim-host --out {{F}}/afile", 2, "afile"),
    (f"launch {G % 'good'} --machine sim-host --out /proc/swerve-launch", 2, "/proc"),
    (f"launch {G % 'lt_good'} --machine evader-pc --out {{F}}/full", 2, "full"),
]
CASES += [(f"launch {G % name} --machine {'evader-pc' if name.startswith('lt_') else 'sim-host'}",
           2, must) for name, must in [
    ("bad_utf8", "bad_utf8"), ("not_toml", "not_toml"), ("empty", "game"),
    ("game_not_table", "game"), ("nodes_table", "nodes"), ("no_machines", "machines"),
    ("params_list", "params"), ("grid1", "grid"), ("grid_huge", "grid"),
    ("grid_str", "grid"), ("grid_float", "grid"), ("time_long", "time_limit"),
    ("time_neg", "time_limit"), ("vpp", "vpp"), ("ve_ge_vp", "ve"), ("ve_eq_vp", "ve"),
    ("vp_zero", "vp"), ("r_nan", "r"), ("l_inf", "l"), ("x0_nan", "x0"), ("x0_short", "x0"),
    ("x0_str", "x0"), ("seed_neg", "seed"), ("seed_str", "seed"), ("dT_zero", "dT"),
    ("case_bad", "case"), ("bound_neg", "bound"), ("inputz", "inputz"),
    ("unknown_node", "plannt"), ("dup_node", "plant"), ("missing_node", "missing_node"),
    ("undeclared_topic", "secret"), ("unknown_machine", "nowhere"),
    ("start_on_bad", "nowhere"), ("id_empty", "id"), ("scenario_bad", "chess"),
    ("listen_bad", "nonsense"), ("listen_port", "99999"), ("listen_str", "listen"),
    ("listen_none", "listen"), ("connect_bad", "udp/:"), ("node_param_bad", "substeps"),
    ("node_param_unknown", "foo"),
    ("lt_speedup", "speedup"), ("lt_speedup_str", "speedup"), ("lt_turn", "turn_x1"),
    ("lt_seed", "seed"), ("lt_clearance", "clearance"), ("lt_split", "irobot-evader"),
    ("lt_unknown_node", "lt-evader2"), ("lt_pursuit_param", "grid"),
    ("lt_port_on_sim", "irobot-evader.port"), ("lt_no_port", "irobot-pursuer.port"),
    ("lt_model", "roomba560"), ("lt_beacons_sim", "cricket-evader.beacons"),
    ("lt_beacons_str", "beacons"), ("lt_two_worlds", "world-evader"),
]]
CASES += [(f"launch {G % 'lt_hil_no_device'} --machine pursuer-pc", 2, "/dev/ttyNOPE0"),
          (f"run --headless --graph {G % 'lt_hil_no_device'}", 2, "irobot-pursuer")]

# service NAME --config FILE (and the irobot driver's own flags)
CASES += [
    ("service", 2, None),
    ("service bogus --config {F}/cfg_vpp.json", 2, "bogus"),
    ("service plant", 2, "config"),
    ("service plant --config /no/such.json", 2, "/no/such.json"),
    ("service plant --config {F}/full", 2, "full"),
    ("service irobot", 2, None),
    ("service irobot --port {F}/afile", 2, "model"),
    ("service irobot --model create2", 2, "port"),
    ("service irobot --port {F}/afile --model bogus", 2, "model"),
    ("service irobot --port {F}/afile --model create2 --connect nonsense --out {C}/o", 2,
     "nonsense"),
    ("service irobot --port {F}/afile --model create2 --out {F}/afile", 2, "afile"),
]
CASES += [(f"service {svc} --config {{F}}/cfg_{name}.json", 2, must) for svc, name, must in [
    ("plant", "not_json", "cfg_not_json"), ("plant", "list", "cfg_list"),
    ("plant", "no_game", "game"), ("plant", "no_bus", "bus"), ("plant", "no_params", "params"),
    ("plant", "game_int", "game"), ("plant", "bus_str", "bus"), ("plant", "bus_mode", "mode"),
    ("plant", "bus_connect_str", "connect"), ("plant", "bus_connect_bad", "nonsense"),
    ("plant", "params_list", "params"), ("plant", "vp_str", "vp"), ("plant", "vp_neg", "vp"),
    ("plant", "ve_ge_vp", "ve"), ("plant", "grid1", "grid"), ("plant", "dT_neg", "dT"),
    ("plant", "x0_str", "x0"), ("plant", "x0_nan", "x0"), ("plant", "vpp", "vpp"),
    ("plant", "out_missing", "out"), ("plant", "out_file", "out"),
    ("pursuer", "grid_float", "grid"), ("pursuer", "vp_str", "vp"),
    ("control-update", "grid1", "grid"), ("control-update", "seed_neg", "seed"),
    ("evader", "ve_ge_vp", "ve"), ("evader", "not_json", "cfg_not_json"),
    ("irobot", "irobot_model", "model"), ("irobot", "irobot_noport", "port"),
    ("irobot", "irobot_watchdog", "watchdog"),
    ("lt-evader", "lt_speedup", "speedup"), ("lt-pursuer", "vp_str", "vp"),
    ("world", "no_params", "params"),
]]

# robot-sim
CASES += [(f"robot-sim {arg}", 2, must) for arg, must in [
    ("--model bogus", "model"), ("--bogus", "bogus"),
    ("--link /no/such/dir/tty", "/no/such/dir"), ("--link /proc/swerve-tty", "/proc"),
    ("--link {F}/afile/tty", "afile"), ("--link {F}/full", "full"),
]]

# plot
CASES += [(f"plot {arg}", 2, must) for arg, must in [
    ("/no/such.npz --out {C}/x.png", "/no/such.npz"),
    ("{F}/afile --out {C}/x.png", "afile"),
    ("{F}/nokeys.npz --out {C}/x.png", "nokeys"),
    ("{F}/v1d.npz --out {C}/x.png", "v1d"),
    ("{F}/badparams.npz --out {C}/x.png", "badparams"),
    ("{F}/labels_noparams.npz --out {C}/x.png", "labels_noparams"),
    ("{F}/truncated.npz --out {C}/x.png", "truncated"),
    ("{F}/full --out {C}/x.png", "full"),
    ("{F}/v1d.npz", "out"),
    ("{F}/nokeys.npz --out /no/such/dir/x.png", None),
    ("{F}/v1d.npz --out /proc/x.png", None),
]]

# experiment left-turn-region / static-game / nash
CASES += [(f"experiment left-turn-region {arg}", 2, must) for arg, must in [
    ("--samples 0 --out {C}/o", "samples"), ("--samples -1 --out {C}/o", "samples"),
    ("--samples abc --out {C}/o", "samples"), ("--samples 1000001 --out {C}/o", "samples"),
    ("--seed -1 --out {C}/o", "seed"), ("--seed x --out {C}/o", "seed"),
    ("--turn bogus --out {C}/o", "turn"), ("--clearance -1 --out {C}/o", "clearance"),
    ("--clearance nan --out {C}/o", "clearance"), ("--clearance 10 --out {C}/o", "clearance"),
    ("--clearance 0.2 --no-guard --out {C}/o", "no-guard"),
    ("", "out"), ("--out {F}/full", "full"), ("--out /proc/swerve-exp", "/proc"),
    ("--out {F}/afile/o", "afile"), ("--out {F}/afile", "afile"),
]]
CASES += [
    ("experiment bogus --out {C}/o", 2, "bogus"),
    ("experiment static-game", 2, "out"),
    ("experiment static-game --out {F}/full", 2, "full"),
    ("experiment static-game --out /proc/swerve-static", 2, "/proc"),
    ("experiment static-game --out {F}/afile", 2, "afile"),
    ("experiment static-game --bogus --out {C}/o", 2, "bogus"),
    ("experiment nash --out {F}/full", 2, "full"),
]

# stop (the manual e-stop)
CASES += [
    ("stop", 2, None),
    ("stop --run /no/such/run", 2, "/no/such/run"),
    ("stop --run {F}/empty", 2, "bus.json"),
    ("stop --run {F}/badbus", 2, "bus.json"),
    ("stop --run {F}/afile", 2, "afile"),
    ("stop --connect nonsense", 2, "nonsense"),
    ("stop --connect tcp/127.0.0.1:99999", 2, "99999"),
    ("stop --run {F}/empty --connect tcp/127.0.0.1:7447", 2, None),
    ("stop --bogus", 2, "bogus"),
]


def test_the_table_is_large_and_distinct():
    lines = [c[0] for c in CASES]
    assert len(set(lines)) == len(lines), [x for x in lines if lines.count(x) > 1]
    assert len(CASES) >= 192
    commands = {line.split()[0] for line in lines if line}
    assert commands >= {"solve", "run", "launch", "service", "robot-sim", "plot",
                        "experiment", "stop"}


# ------------------------------------------------------------------------------ the runner

class ForkServer:
    def __init__(self, cwd: Path) -> None:
        self.p = subprocess.Popen([sys.executable, str(HERE / "cli_forkserver.py")],
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                  cwd=cwd)
        assert json.loads(self.p.stdout.readline()) == {"ready": True}

    def run(self, argv: list[str], cwd: Path, timeout: float) -> dict:
        self.p.stdin.write(json.dumps({"argv": argv, "cwd": str(cwd), "timeout": timeout}) + "\n")
        self.p.stdin.flush()
        return json.loads(self.p.stdout.readline())

    def close(self) -> None:
        self.p.stdin.close()
        try:
            self.p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.p.wait()


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    s = ForkServer(tmp_path_factory.mktemp("server"))
    yield s
    s.close()


def _snapshot(root: Path) -> dict:
    out = {}
    for dirpath, dirs, files in os.walk(root):
        for name in dirs + files:
            p = Path(dirpath) / name
            st = p.lstat()
            out[str(p.relative_to(root))] = (st.st_size, st.st_mtime_ns)
    return out


@pytest.mark.parametrize("line,expected,must", CASES, ids=[c[0] or "<empty>" for c in CASES])
def test_bad_command_line(line, expected, must, fixtures, server, tmp_path):
    case = tmp_path / "case"
    case.mkdir()
    argv = [a.replace("{F}", str(fixtures)).replace("{C}", str(case))
            for a in shlex.split(line)]
    before = _snapshot(fixtures)
    res = server.run(argv, case, TIMEOUT_S)
    err = (case / ".stderr").read_text(errors="replace")
    lines = [x for x in err.splitlines() if x.strip()]
    assert not res["timed_out"], f"still running after {TIMEOUT_S:g} s; stderr: {err[-500:]}"
    assert res["rc"] == expected, f"exit {res['rc']}, expected {expected}; stderr: {err[-800:]}"
    assert res["left_running"] == 0, "left processes running"
    if expected == 2:
        assert "Traceback" not in err, err[-800:]
        assert len(lines) == 1, f"{len(lines)} lines on stderr: {err[-800:]}"
        assert lines[0].startswith("swerve: error: "), lines[0]
        if must is not None:
            assert must.lower() in lines[0].lower(), f"{must!r} not named in: {lines[0]}"
        written = sorted(p.name for p in case.iterdir() if p.name not in (".stdout", ".stderr"))
        assert written == [], f"wrote {written} before refusing"
    assert _snapshot(fixtures) == before, "changed the fixtures"


def test_the_entry_point_behaves_as_the_table(tmp_path):
    """A few lines through the installed `swerve` script (not a fork of the test's server)."""
    swerve = Path(sys.executable).with_name("swerve")
    for line in ("run --grid 1", "frobnicate", "stop"):
        p = subprocess.run([str(swerve), *line.split()], capture_output=True, text=True,
                           cwd=tmp_path, timeout=60)
        assert p.returncode == 2, (line, p.stderr)
        assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr
    assert list(tmp_path.iterdir()) == []
