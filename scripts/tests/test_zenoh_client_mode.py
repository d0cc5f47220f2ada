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
