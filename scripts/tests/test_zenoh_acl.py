"""Who may set parameters is decided by Zenoh's access control: with the node
in client mode behind a router whose ACL denies `query` on
`**/set_parameters/**` to one peer (identified by its Zenoh id), that peer's
request gets no reply and changes nothing, while another peer's request is
accepted and recorded. This is the deployment the README describes
(zenohd with `access_control`, TLS optional); loopback only.

Reference: stats.csv's param_changes column, which lists every change applied.
"""
import csv
import signal
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from baryon_ros import service_typestore, set_parameter  # noqa: E402
from conftest import client_mode_node, free_endpoint, zenoh_session  # noqa: E402

INTRUDER = "aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa"


def test_acl_refuses_a_denied_peer(baryon, tmp_path):
    endpoint = free_endpoint()
    router = zenoh_session("router", endpoint, listen=True, acl={
        "enabled": True, "default_permission": "allow",
        "rules": [{"id": "no_set", "messages": ["query"], "flows": ["ingress"], "permission": "deny",
                   "key_exprs": ["**/set_parameters/**"]}],
        "subjects": [{"id": "intruder", "zids": [INTRUDER]}],
        "policies": [{"rules": ["no_set"], "subjects": ["intruder"]}],
    })
    node = client_mode_node(baryon, tmp_path, endpoint)
    ts = service_typestore()
    try:
        time.sleep(1.5)
        friend = zenoh_session("client", endpoint)
        ok, reason = set_parameter(friend, ts, "gravity.opening_angle", 0.55)
        assert ok, reason
        friend.close()
        intruder = zenoh_session("client", endpoint, zid=INTRUDER)
        with pytest.raises(TimeoutError):
            set_parameter(intruder, ts, "gravity.opening_angle", 0.9)
        intruder.close()
        time.sleep(0.5)
    finally:
        node.send_signal(signal.SIGINT)
        err = node.communicate(timeout=60)[1]
        router.close()
    assert node.returncode == 0, err
    changes = [r["param_changes"] for r in csv.DictReader(open(tmp_path / "stats.csv")) if r["param_changes"]]
    assert changes == ["gravity.opening_angle=0.55"], changes
