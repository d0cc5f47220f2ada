"""The live node of a run over 2 MPI processes (`mpirun -np 2 baryon run`):
rank 0 publishes the whole run — the stats count every rank's particles, the
clouds hold `live.cloud_max_points` points drawn from both ranks (more than
either rank holds alone at a budget above half the particles) — and takes
parameter changes through the standard `set_parameters` service: a valid
change is applied on every rank before the same step (the run goes on and
reports it), one out of range is refused with its reason, `run.paused` holds
every rank (the stats stop, then go on), and a branch call is refused with
the reason (a run over several processes does not branch).

References: the run's own outputs (/baryon/stats, /baryon/dark_matter,
stats.csv and ranks.csv); Open MPI on shared memory and loopback TCP only,
Zenoh on loopback, every loop bounded in time.
"""
import csv
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from baryon_ros import (branch, cloud_to_numpy, parse_key, retry, service_typestore,  # noqa: E402
                        set_parameter, zenoh_client)
from conftest import Node, free_endpoint  # noqa: E402

MPIRUN = ["mpirun", "--oversubscribe", "--allow-run-as-root", "-np", "2",
          "--mca", "btl", "self,vader,tcp", "--mca", "btl_tcp_if_include", "lo",
          "--mca", "oob_tcp_if_include", "lo", "--bind-to", "none"]


def test_live_node_over_two_ranks(baryon, tmp_path):
    endpoint = free_endpoint()
    n, budget = 3000, 2000
    node = Node(MPIRUN + [baryon, "--threads", "1", "run", "config/plummer.toml", "--quiet",
                          "--out", str(tmp_path), "--set", f"ic.n={n}", "--set", "time.end_myr=400",
                          "--set", f"live.cloud_max_points={budget}",
                          "--set", f'live.zenoh_listen=["{endpoint}"]'], timeout=180)
    ts = service_typestore()
    stats, clouds = [], []
    try:
        session = zenoh_client(endpoint)
        sub = session.declare_subscriber("0/baryon/stats/**", lambda s: stats.append(
            ts.deserialize_cdr(s.payload.to_bytes(), parse_key(s.key_expr)[2])))
        cloud_sub = session.declare_subscriber("0/baryon/dark_matter/**", lambda s: clouds.append(
            ts.deserialize_cdr(s.payload.to_bytes(), parse_key(s.key_expr)[2])))
        deadline = node.deadline
        accepted = retry(lambda: set_parameter(session, ts, "gravity.opening_angle", 0.5), deadline)
        refused = retry(lambda: set_parameter(session, ts, "gravity.opening_angle", 3.0), deadline)
        answer = retry(lambda: branch(session, ts, ["fb:feedback.efficiency=0.3"]), deadline)
        while len(stats) < 5 and node.running():
            time.sleep(0.05)
        assert retry(lambda: set_parameter(session, ts, "run.paused", True), deadline) == (True, "")
        time.sleep(0.5)
        held_from = len(stats)
        time.sleep(1.0)
        held_to = len(stats)
        assert retry(lambda: set_parameter(session, ts, "run.paused", False), deadline) == (True, "")
        err = node.wait()
        sub.undeclare()
        cloud_sub.undeclare()
        session.close()
    finally:
        node.kill()

    assert accepted == (True, ""), accepted
    ok, reason = refused
    assert not ok and "out of range [0.05, 1.2]" in reason, reason
    assert list(answer.accepted) == [] and len(answer.refused) == 1, answer
    assert "does not branch" in answer.refused[0], answer.refused
    assert held_to == held_from, f"paused on every rank: {held_to - held_from} stats while held"
    assert stats and all(s.n_particles == n for s in stats), "stats count both ranks' particles"
    assert stats[-1].t_myr > 399.0, "the run went on to its end after the pause"
    assert clouds, "clouds published"
    points = [len(cloud_to_numpy(c)["x"]) for c in clouds]
    with open(tmp_path / "ranks.csv") as f:
        held = [int(r["particles"]) for r in csv.DictReader(f)]
    assert len(held) == 2 and sum(held) == n, held
    assert all(p == budget for p in points), points
    assert budget > max(held), "the budget needs both ranks' particles"
    # The change reached stats.csv with the step it applied at, and the run's
    # parameters (published in every stats message) carry it.
    with open(tmp_path / "stats.csv") as f:
        rows = list(csv.DictReader(f))
    changed = [r for r in rows if "gravity.opening_angle=0.5" in r["param_changes"]]
    assert len(changed) == 1, [r["param_changes"] for r in rows if r["param_changes"]]
    last = dict(zip(stats[-1].parameter_names, stats[-1].parameter_values))
    assert abs(last["gravity.opening_angle"] - 0.5) < 1e-12, last
    assert "over 2 processes" in err, err
