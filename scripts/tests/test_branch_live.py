"""Branching a live run through the `/baryon/branch` service over Zenoh: the
running galaxy forks into the variants asked for (refused ones come back with
their reason), each publishes under `/baryon/<variant>/` and takes its own
parameter changes through `/baryon/<variant>/set_parameters` (a change to one
leaves the others untouched); one MCAP holds every variant's topics, one Rerun
recording every variant's subtree with a blueprint that shows them side by
side; each variant's folder reads as a run; and a variant forked live equals,
bit for bit, the run resumed from the checkpoint at the fork with its overrides.

References: the run's own outputs (stats.csv per variant, run.mcap read with
the mcap package, run.rrd through `rerun rrd verify/print` of rerun-sdk 0.36.3)
and a second `baryon run --resume ... --variant` from the checkpoint at the
fork; loopback only, every loop bounded in time.
"""
import csv
import re
import shutil
import subprocess
import sys
import time
import tomllib
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from baryon_ros import branch, parse_key, retry, service_typestore, set_parameter, zenoh_client  # noqa: E402
from conftest import ROOT, Node, free_endpoint  # noqa: E402

GALAXY = ["--set", "ic.n_per_type=2000", "--set", "ic.relax_myr=0",
          "--set", "gravity.softening_kpc=0.5", "--set", "output.snapshot_every_myr=5"]
RERUN = str(Path(sys.executable).parent / "rerun")


def test_branch_service_forks_the_live_run(baryon, tmp_path):
    out = tmp_path / "run"
    endpoint = free_endpoint()
    node = Node([baryon, "run", "config/sb_galaxy.toml", "--quiet", "--out", str(out), *GALAXY,
                 "--set", "time.end_myr=24", "--set", f'live.zenoh_listen=["{endpoint}"]'],
                timeout=240)
    ts = service_typestore()
    stats = {}
    try:
        session = zenoh_client(endpoint)

        def on_stats(sample):
            topic = parse_key(sample.key_expr)[1]
            stats.setdefault(topic, []).append(
                ts.deserialize_cdr(sample.payload.to_bytes(), "baryon_msgs/msg/GalaxyStats"))

        sub = session.declare_subscriber("0/baryon/**/baryon_msgs::msg::dds_::GalaxyStats_/*", on_stats)
        comparisons = []
        cmp_sub = session.declare_subscriber(
            "0/baryon/comparison/baryon_msgs::msg::dds_::BranchComparison_/*",
            lambda sample: comparisons.append(ts.deserialize_cdr(
                sample.payload.to_bytes(), "baryon_msgs/msg/BranchComparison")))
        deadline = node.deadline
        # Held between steps while the variants are set up.
        assert retry(lambda: set_parameter(session, ts, "run.paused", True), deadline) == (True, "")
        answer = retry(lambda: branch(session, ts, [
            "fb:feedback.efficiency=0.3", "h2=off", "nope=1", "feedback.efficiency=7", "gravity=off"]),
            deadline)
        assert list(answer.accepted) == ["fb", "no_h2"], answer
        refused = "\n".join(answer.refused)
        assert len(answer.refused) == 3, refused
        for reason in ["unknown variant key nope", "expected a number in [0, 1]",
                       "gravity cannot be switched in a branch"]:
            assert reason in refused, refused
        fork_step = answer.step
        # Each variant's own node takes its own changes, checked against its own modules.
        assert set_parameter(session, ts, "gravity.opening_angle", 0.5, node="/baryon/fb") == (True, "")
        ok, reason = set_parameter(session, ts, "gravity.opening_angle", 3.0, node="/baryon/no_h2")
        assert not ok and "out of range" in reason
        again = branch(session, ts, ["fb:h2=off"])
        assert list(again.accepted) == [] and "exists" in again.refused[0], again
        # The ROS graph: a node per variant, the service of the run's node.
        tokens = [str(r.ok.key_expr) for r in session.liveliness().get("@ros2_lv/0/**", timeout=5.0)
                  if r.ok is not None]
        assert any(t.endswith("/NN/%/%baryon/fb") for t in tokens), tokens
        assert any("/SS/" in t and "%baryon%branch/baryon_msgs::srv::dds_::Branch_/RIHS01_" in t
                   for t in tokens), tokens
        assert set_parameter(session, ts, "run.paused", False) == (True, "")
        node.wait()
        sub.undeclare()
        cmp_sub.undeclare()
        session.close()
    finally:
        node.kill()

    # Published under each variant's namespace; the change shows in fb's stats only.
    def theta(topic):
        return [dict(zip(m.parameter_names, m.parameter_values))["gravity.opening_angle"]
                for m in stats[topic]]
    assert theta("/baryon/fb/stats")[-1] == 0.5
    assert set(theta("/baryon/stats")) == {0.7} and set(theta("/baryon/no_h2/stats")) == {0.7}
    assert all(m.h2_fraction == 0.0 for m in stats["/baryon/no_h2/stats"])

    manifest = tomllib.loads((out / "branches.toml").read_text())
    assert [v["name"] for v in manifest["variant"]] == ["base", "fb", "no_h2"]
    assert all(v["step"] == fork_step for v in manifest["variant"])

    def rows(d):
        return list(csv.DictReader(open(d / "stats.csv")))
    trunk = rows(out)
    assert int(trunk[-1]["step"]) <= fork_step
    for v in ["base", "fb", "no_h2"]:
        r = rows(out / v)
        assert [x["step"] for x in r[:len(trunk)]] == [x["step"] for x in trunk], v
        assert int(r[-1]["step"]) > fork_step + 10, v
        changes = [c for x in r for c in x["param_changes"].split(";") if c and "run.paused" not in c]
        assert changes == (["gravity.opening_angle=0.5"] if v == "fb" else []), (v, changes)

    # One MCAP with every variant's topics.
    from mcap.reader import make_reader
    recorded = {}
    with open(out / "run.mcap", "rb") as f:
        for _s, c, m in make_reader(f).iter_messages():
            recorded.setdefault(c.topic, []).append(m.data)
    topics = set(recorded)

    def decode(data, ty):
        return ts.deserialize_cdr(bytes(data), ty)
    for v in ["", "/fb", "/no_h2"]:
        for t in ["gas", "stats", "sfr", "h2_fraction"]:
            assert f"/baryon{v}/{t}" in topics, (v, t, topics)
    events = [(e.node, p.name, p.value.double_value)
              for e in (decode(d, "rcl_interfaces/msg/ParameterEvent") for d in recorded["/parameter_events"])
              for p in e.changed_parameters if p.name != "run.paused"]
    assert events == [("/baryon/fb", "gravity.opening_angle", 0.5)], events

    # The comparison: one row per variant at the first step at or after each
    # Myr after the fork, the same numbers as each variant's own stats topic
    # then (recorded at every step), on /baryon/comparison, in the MCAP and
    # in comparison.csv.
    compared = [decode(d, "baryon_msgs/msg/BranchComparison") for d in recorded["/baryon/comparison"]]
    assert len(compared) >= 10 and [list(r.variant) for r in compared] == [["base", "fb", "no_h2"]] * len(compared)
    assert [r.t_myr for r in compared] == sorted(set(r.t_myr for r in compared))
    assert all(r.t_myr == round(r.t_myr) and r.t_myr > answer.time_myr for r in compared)
    assert [r.t_myr for r in comparisons] == [r.t_myr for r in compared]
    own = {v: [decode(d, "baryon_msgs/msg/GalaxyStats") for d in recorded[f"/baryon{p}/stats"]]
           for v, p in [("base", ""), ("fb", "/fb"), ("no_h2", "/no_h2")]}
    for r in compared:
        for j, v in enumerate(r.variant):
            first = next(m for m in own[v] if m.t_myr >= r.t_myr - 1e-9)
            got = (r.sfr_msun_per_yr[j], r.gas_mass_msun[j], r.h2_fraction[j], r.cold_fraction[j])
            assert got == (first.sfr_msun_per_yr, first.gas_mass_msun, first.h2_fraction,
                           first.cold_fraction), (v, r.t_myr)
    table = list(csv.DictReader(open(out / "comparison.csv")))
    assert [(float(x["t_myr"]), x["variant"]) for x in table] == \
        [(r.t_myr, v) for r in compared for v in r.variant]
    assert all(float(x["h2_fraction"]) == 0.0 for x in table if x["variant"] == "no_h2")

    # One Rerun recording: a subtree per variant, their 3D views side by side.
    subprocess.run([RERUN, "analytics", "disable"], check=True, capture_output=True, timeout=60)
    v = subprocess.run([RERUN, "rrd", "verify", str(out / "run.rrd")], capture_output=True, text=True,
                       timeout=120)
    assert v.returncode == 0, v.stderr
    printed = subprocess.run([RERUN, "rrd", "print", "-vvv", str(out / "run.rrd")],
                             check=True, capture_output=True, text=True, timeout=120).stdout
    for entity in ["/particles/gas", "/variants/fb/particles/gas", "/variants/no_h2/particles/gas",
                   "/variants/fb/stats/sfr/sfr_msun_per_yr", "/stats/sfr/sfr_msun_per_yr"]:
        assert f"entity_path: {entity} " in printed, entity
    # The last blueprint: a 3D view per variant, each on its subtree, and
    # plots overlaying every variant's series.
    for name, origin in [("base", "/particles"), ("fb", "/variants/fb/particles"),
                         ("no_h2", "/variants/no_h2/particles")]:
        assert re.search(rf"\[3D\]\s*┆ \[{name}\]\s*┆ \[{origin}\]", printed), name
    assert "[+ /stats/mass/gas_msun, + /variants/fb/stats/mass/gas_msun, + /variants/no_h2/stats/mass/gas_msun]" \
        in printed
    assert "[+ /stats/fraction/h2, + /variants/fb/stats/fraction/h2, + /variants/no_h2/stats/fraction/h2]" \
        in printed

    # A variant forked live is the run resumed at the fork with its overrides.
    again = tmp_path / "resumed"
    again.mkdir()
    for f in ["checkpoint.bin", "config.toml", "stats.csv"]:
        shutil.copy(out / f, again / f)
    subprocess.run([baryon, "run", "--resume", str(again), "--quiet", "--variant", "h2=off",
                    "--set", "live.enabled=false", "--set", "output.mcap=false",
                    "--set", "output.rerun=false"],
                   cwd=ROOT, check=True, capture_output=True, timeout=240)
    assert (again / "checkpoint.bin").read_bytes() == (out / "no_h2" / "checkpoint.bin").read_bytes()
    def without_wall(d):
        return [{k: x for k, x in r.items() if k != "wall_s"} for r in rows(d)]
    assert without_wall(again) == without_wall(out / "no_h2")
