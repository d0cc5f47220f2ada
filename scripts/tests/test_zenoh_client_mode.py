"""With live.zenoh_mode = "client" the node connects to a Zenoh router and a
subscriber on the same router receives its topics.

The router is an eclipse-zenoh session in router mode listening on a free
loopback port (the role zenohd plays), multicast scouting off.
"""
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from baryon_ros import parse_key, typestore, zenoh_session  # noqa: E402
from conftest import Node, free_endpoint  # noqa: E402


def test_client_mode_through_a_router(baryon, tmp_path):
    endpoint = free_endpoint()
    router = zenoh_session("router", endpoint, listen=True)
    ts = typestore()
    got = []
    sub = router.declare_subscriber("0/baryon/sfr/**", lambda s: got.append(
        (parse_key(s.key_expr)[2], ts.deserialize_cdr(s.payload.to_bytes(), "std_msgs/msg/Float64").data)))
    try:
        node = Node([baryon, "run", "config/plummer.toml", "--quiet", "--out", str(tmp_path),
                     "--set", "ic.n=1000", "--set", "time.end_myr=100",
                     "--set", 'live.zenoh_mode="client"', "--set", f'live.zenoh_connect=["{endpoint}"]'])
        node.wait()
        time.sleep(0.2)
    finally:
        sub.undeclare()
        router.close()
    assert len(got) >= 10 and all(t == "std_msgs/msg/Float64" and v == 0.0 for t, v in got)


def test_peer_joins_a_router_on_its_listen_endpoint(baryon, tmp_path):
    """A router (rmw_zenohd's role) already listening on the node's listen
    endpoint (by default tcp/127.0.0.1:7447, the port rmw_zenohd binds): the
    node does as an rmw_zenoh node does — a peer connected to the router,
    listening on a free port of its own — instead of failing on the taken
    port, and the router's subscribers and a set_parameters call through it
    reach it. A second node on the same endpoint joins the same way."""
    from baryon_ros import service_typestore, set_parameter
    endpoint = free_endpoint()
    router = zenoh_session("router", endpoint, listen=True)
    ts = service_typestore()
    got = {}
    sub = router.declare_subscriber("0/**/sfr/**", lambda s: got.setdefault(parse_key(s.key_expr)[1], []).append(1))
    nodes = []
    try:
        for k, name in enumerate(["baryon", "second"]):
            nodes.append(Node([baryon, "run", "config/plummer.toml", "--quiet", "--out", str(tmp_path / name),
                               "--set", "ic.n=1000", "--set", "time.end_myr=400",
                               "--set", f'live.node_name="{name}"', "--set", f'live.topic_prefix="/{name}"',
                               "--set", f'live.zenoh_listen=["{endpoint}"]']))
        deadline = time.time() + 30
        answer = None
        while answer is None and time.time() < deadline:
            try:
                answer = set_parameter(router, ts, "live.publish_every", 2, node="/second")
            except TimeoutError:
                time.sleep(0.2)
        for n in nodes:
            err = n.wait()
            assert "connected to it" in err, err
        time.sleep(0.2)
    finally:
        sub.undeclare()
        router.close()
        for n in nodes:
            n.kill()
    assert answer == (True, "")
    assert len(got.get("/baryon/sfr", [])) >= 10 and len(got.get("/second/sfr", [])) >= 10, \
        {k: len(v) for k, v in got.items()}
    changes = [r for r in open(tmp_path / "second" / "stats.csv") if "live.publish_every=2" in r]
    assert changes


def test_zenoh_config_file_and_rmw_zenoh_variables(baryon, tmp_path):
    """A standard Zenoh JSON5 file (`--zenoh-config`, or ZENOH_SESSION_CONFIG_URI
    as rmw_zenoh reads it) sets the session, and ZENOH_CONFIG_OVERRIDE's
    `key=value` entries apply on top: a client on the endpoint they name
    receives the topics (the scene's own listen endpoint is not used)."""
    import json
    import os
    from baryon_ros import zenoh_client
    e1, e2 = free_endpoint(), free_endpoint()
    conf = tmp_path / "session.json5"
    conf.write_text(json.dumps({"mode": "peer", "listen": {"endpoints": [e1]},
                                "scouting": {"multicast": {"enabled": False}}}))
    ts = typestore()
    for how, endpoint, env, extra in [
            ("file", e1, {}, ["--zenoh-config", str(conf)]),
            ("uri+override", e2, {"ZENOH_SESSION_CONFIG_URI": str(conf),
                                  "ZENOH_CONFIG_OVERRIDE": f'listen/endpoints=["{e2}"]'}, [])]:
        got = []
        os.environ.update(env)
        try:
            node = Node([baryon, "run", "config/plummer.toml", "--quiet", "--out", str(tmp_path / how),
                         "--set", "ic.n=1000", "--set", "time.end_myr=400", *extra])
        finally:
            for k in env:
                del os.environ[k]
        try:
            session = zenoh_client(endpoint)
            sub = session.declare_subscriber("0/baryon/sfr/**", lambda s: got.append(
                ts.deserialize_cdr(s.payload.to_bytes(), "std_msgs/msg/Float64").data))
            node.wait()
            sub.undeclare()
            session.close()
        finally:
            node.kill()
        assert len(got) >= 10, (how, len(got))
    import subprocess
    r = subprocess.run([baryon, "run", "config/plummer.toml", "--quiet", "--out", str(tmp_path / "bad"),
                        "--zenoh-config", str(tmp_path / "missing.json5")], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode != 0 and "missing.json5" in r.stderr, r.stderr
