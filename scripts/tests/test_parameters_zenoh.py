"""Run-time parameters through the standard rcl_interfaces `set_parameters`
service over Zenoh: a valid change is accepted, echoed on /parameter_events,
applied between steps and shows in stats.csv, in the stats topic and in the MCAP
recording; out-of-range, unknown
and module-less changes are refused with a reason and the run goes on unchanged.

Reference: the run's own outputs (stats.csv, /baryon/stats, run.mcap) after the
calls; loopback only, every loop bounded in time.
"""
import csv
import re
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from baryon_ros import (describe_parameters, parameter_types, parse_key, service_typestore,  # noqa: E402
                        set_parameter, zenoh_client)
from conftest import ROOT, Node, free_endpoint  # noqa: E402


def reason_range(reason):
    """The [min, max] a refusal names."""
    return re.search(r"out of range \[([^,]+), ([^\]]+)\]", reason).groups()


def test_set_parameters_over_zenoh(baryon, tmp_path):
    endpoint = free_endpoint()
    node = Node([baryon, "run", "config/plummer.toml", "--quiet", "--out", str(tmp_path),
                 "--set", "ic.n=3000", "--set", "time.end_myr=300",
                 "--set", f'live.zenoh_listen=["{endpoint}"]'])
    ts = service_typestore()
    stats = []
    answers = {}
    try:
        deadline = node.deadline
        session = zenoh_client(endpoint)
        sub = session.declare_subscriber("0/baryon/stats/**", lambda s: stats.append(
            ts.deserialize_cdr(s.payload.to_bytes(), parse_key(s.key_expr)[2])))
        logs = []
        log_sub = session.declare_subscriber("0/rosout/**", lambda s: logs.append(
            ts.deserialize_cdr(s.payload.to_bytes(), "rcl_interfaces/msg/Log")))
        events = []
        ev_sub = session.declare_subscriber("0/parameter_events/**", lambda s: events.append(
            ts.deserialize_cdr(s.payload.to_bytes(), "rcl_interfaces/msg/ParameterEvent")))
        for name, value in [("gravity.opening_angle", 0.5), ("gravity.opening_angle", 3.0),
                            ("feedback.efficiency", 0.1), ("no.such_parameter", 1.0),
                            ("gravity.opening_angle", True), ("live.publish_every", 2)]:
            while time.time() < deadline:
                try:
                    answers[(name, value)] = set_parameter(session, ts, name, value)
                    break
                except TimeoutError:
                    time.sleep(0.2)
        names = ["gravity.opening_angle", "live.publish_every", "feedback.efficiency", "run.paused",
                 "no.such_parameter"]
        described = describe_parameters(session, ts, names)
        types = parameter_types(session, ts, names)
        cli = subprocess.run([sys.executable, "scripts/set_param.py", "--connect", endpoint,
                              "--describe", "gravity.opening_angle"], cwd=ROOT, capture_output=True,
                             text=True, timeout=30)
        node.wait()
        sub.undeclare()
        ev_sub.undeclare()
        log_sub.undeclare()
        session.close()
    finally:
        node.kill()

    assert answers[("gravity.opening_angle", 0.5)] == (True, "")
    ok, reason = answers[("gravity.opening_angle", 3.0)]
    assert not ok and "out of range [0.05, 1.2]" in reason
    ok, reason = answers[("feedback.efficiency", 0.1)]
    assert not ok and "needs the feedback module" in reason
    ok, reason = answers[("no.such_parameter", 1.0)]
    assert not ok
    ok, reason = answers[("gravity.opening_angle", True)]
    assert not ok
    assert answers[("live.publish_every", 2)][0]
    # Described as validated: the range in the refusal is the descriptor's.
    d = {x.name: x for x in described}
    lo, hi = map(float, reason_range(answers[("gravity.opening_angle", 3.0)][1]))
    theta = d["gravity.opening_angle"]
    assert theta.type == 3 and not theta.read_only and "opening angle" in theta.description
    assert [(r.from_value, r.to_value) for r in theta.floating_point_range] == [(lo, hi)]
    assert d["live.publish_every"].type == 2 and d["live.publish_every"].integer_range[0].from_value == 1
    assert d["feedback.efficiency"].read_only and "does not enable" in d["feedback.efficiency"].additional_constraints
    assert types == [3, 2, 3, 1, 0]
    assert cli.returncode == 0, cli.stderr
    assert "Parameter name: gravity.opening_angle\n  Type: double" in cli.stdout
    assert f"Min value: {lo}" in cli.stdout and f"Max value: {hi}" in cli.stdout
    # Each refusal is also a warning on the node's /rosout (rcl_interfaces/msg/Log, WARN = 30).
    warned = [(m.level, m.name, m.msg) for m in logs]
    assert any(lv == 30 and name == "baryon" and "gravity.opening_angle" in msg and "out of range" in msg
               for lv, name, msg in warned), warned
    assert (20, "baryon", "the run ended") in warned, warned
    assert [msg.split(" refused")[0] for lv, _, msg in warned if lv == 30] == [
        "parameter change gravity.opening_angle = 3",
        "parameter change feedback.efficiency = 0.1",
        "parameter change no.such_parameter = 1",
        "parameter change gravity.opening_angle = true"], warned
    changed_events = [(p.name, p.value.double_value) for e in events for p in e.changed_parameters]
    assert ("gravity.opening_angle", 0.5) in changed_events, changed_events
    assert all(e.node == "/baryon" for e in events)

    rows = list(csv.DictReader(open(tmp_path / "stats.csv")))
    changed = [r for r in rows if r["param_changes"]]
    assert [r["param_changes"] for r in changed] == ["gravity.opening_angle=0.5", "live.publish_every=2"]
    assert all("3" not in r["param_changes"] and "feedback" not in r["param_changes"] for r in rows)
    theta = [dict(zip(m.parameter_names, m.parameter_values))["gravity.opening_angle"] for m in stats]
    assert theta[0] == 0.7 and theta[-1] == 0.5
    # After publish_every = 2, only even steps are published.
    step_of_change = int(changed[-1]["step"])
    later = [m.step for m in stats if m.step > step_of_change + 2]
    assert later and all(s % 2 == 0 for s in later)

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(tmp_path / "run.mcap", "rb") as f:
        recorded = [m for _s, c, _m, m in make_reader(f, decoder_factories=[DecoderFactory()])
                    .iter_decoded_messages(topics=["/parameter_events"])]
    # Recorded as published live: rcl_interfaces/msg/ParameterEvent naming the node.
    assert [(m.node, p.name, p.value.type, p.value.double_value or p.value.integer_value)
            for m in recorded for p in m.changed_parameters] == \
        [("/baryon", "gravity.opening_angle", 3, 0.5), ("/baryon", "live.publish_every", 2, 2)]
