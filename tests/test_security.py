"""Who may command the robot and who may publish its world: user/password, mutual TLS and access
control, with the example configurations of ``configs/`` (their placeholders replaced by generated
files, so that the committed examples are exactly what runs here).

Real ``qpredund serve`` processes on free loopback ports, scouting off, stopped by their PID. The
certificates are made by the test in its tmp dir (openssl, else the ``cryptography`` package);
nothing secret is committed. tests/test_rust_client.py checks the Rust client against TLS +
user/password; here it is the Python client, mutual TLS and the access policy.
"""

from __future__ import annotations

import json
import time

import pytest
import zenoh

import re

import numpy as np

from qpredund._generated.qpredund.v1 import controller_pb2 as pb
from qpredund.client import Client, ServiceTimeout, ServiceUnavailable, model_request
from qpredund.examples import paper_example
from qpredund.geometry import Circle
from qpredund.references import ReferenceLaw
from qpredund.robots import load_robot
from qpredund.service.process import free_port
from qpredund.wire import request_from_problem

from reliability_helpers import (CONFIGS, assert_safe_qp, certificate_tool, config_from_example,
                                 json_config, launch_server, probe_session, replies,
                                 server_id, server_zid, stopped_counts, wait_until)
from service_fixtures import start_server

pytestmark = pytest.mark.reliability

PROBLEM = paper_example(qdot_limit=0.12)
USERS = {"robot": "s3cret-robot", "perception": "s3cret-eyes", "intruder": "valid-but-not-allowed",
         "qpredund-server": "s3cret-server"}
NO_REPLY = (ServiceUnavailable, ServiceTimeout)


def _dictionary(tmp_path) -> str:
    path = tmp_path / "users.txt"
    path.write_text("".join(f"{user}:{password}\n" for user, password in USERS.items()))
    path.chmod(0o600)
    return str(path)


def _usrpwd_server_config(name: str, tmp_path):
    return config_from_example(name, {
        "/etc/qpredund/users.txt": _dictionary(tmp_path),
        "CHANGE-ME-server-password": USERS["qpredund-server"]}, tmp_path / name)


def _credentials(tmp_path, user: str, password: str):
    return json_config(tmp_path / f"client-{user}-{password}.json5", {
        "mode": "client", "transport": {"auth": {"usrpwd": {"user": user, "password": password}}}})


def _served(client: Client) -> pb.SolveResponse:
    response = client.solve(PROBLEM)
    assert response.status == pb.STATUS_OK
    assert_safe_qp(PROBLEM, response)
    return response


def test_example_configs_are_zenoh_configs():
    """Each example parses as a Zenoh 1.10 config and says what it claims."""
    usrpwd = zenoh.Config.from_file(str(CONFIGS / "zenoh-usrpwd.json5"))
    assert json.loads(usrpwd.get_json("transport/auth/usrpwd/dictionary_file"))
    tls = zenoh.Config.from_file(str(CONFIGS / "zenoh-tls.json5"))
    assert json.loads(tls.get_json("transport/link/tls/enable_mtls")) is True
    for name, names in (("zenoh-acl.json5", "usernames"), ("zenoh-acl-tls.json5",
                                                         "cert_common_names")):
        acl = zenoh.Config.from_file(str(CONFIGS / name))
        control = json.loads(acl.get_json("access_control"))
        assert control["enabled"] is True and control["default_permission"] == "deny"
        rules = {rule["id"]: rule for rule in control["rules"]}
        subjects = {subject["id"]: subject for subject in control["subjects"]}
        for policy in control["policies"]:
            assert set(policy["rules"]) <= set(rules) and set(policy["subjects"]) <= set(subjects)
        assert {key: s[names] for key, s in subjects.items()} == {
            "controllers": ["robot"], "perception": ["perception"]}
        granted = {(subject, message, key) for policy in control["policies"]
                   for subject in policy["subjects"] for rule in policy["rules"]
                   for message in rules[rule]["messages"] for key in rules[rule]["key_exprs"]
                   if "ingress" in rules[rule]["flows"]}
        # what each subject may send the server: controllers query, perception puts worlds
        assert granted == {("controllers", "query", "qpredund/**"),
                           ("controllers", "liveliness_query", "qpredund/**"),
                           ("perception", "put", "qpredund/worlds/**"),
                           ("perception", "liveliness_query", "qpredund/worlds/**")}
    assert json.loads(zenoh.Config.from_file(str(CONFIGS / "zenoh-acl-tls.json5")).get_json(
        "transport/link/tls/enable_mtls")) is True


def test_user_password(tmp_path):
    """Right credentials: replies. Wrong password, unknown user, none: no session, no reply."""
    config = _usrpwd_server_config("zenoh-usrpwd.json5", tmp_path)
    with start_server("--workers", "1", "--zenoh-config", str(config)) as server:
        with Client(connect=[server.endpoint], timeout=2.0,
                    zenoh_config_file=_credentials(tmp_path, "robot", USERS["robot"])) as client:
            _served(client)
        for user, password in (("robot", "wrong"), ("nobody", "s3cret-robot"), (None, None)):
            path = _credentials(tmp_path, user, password) if user else None
            with pytest.raises(ServiceUnavailable, match="cannot open a Zenoh session"):
                Client(connect=[server.endpoint], timeout=2.0, zenoh_config_file=path)
        server.stop()
    assert stopped_counts(server)["solved"] == 1


@pytest.fixture(scope="module")
def certificates(tmp_path_factory):
    tool = certificate_tool()
    if tool is None:
        pytest.skip("neither openssl nor the cryptography package is installed: they make the "
                    "test certificates of the TLS test")
    from reliability_helpers import make_certificates

    return make_certificates(tmp_path_factory.mktemp("certificates"), tool)


def test_mutual_tls(tmp_path, certificates):
    """A client with a certificate of the CA gets replies; one without a certificate, with a
    self-signed one (same common name), without the CA, or over plain tcp/ gets no session."""
    certs = certificates
    config = config_from_example("zenoh-tls.json5", {
        "/etc/qpredund/tls/server.pem": str(certs.server_cert),
        "/etc/qpredund/tls/server.key": str(certs.server_key),
        "/etc/qpredund/tls/ca.pem": str(certs.ca)}, tmp_path / "server-tls.json5")
    port = free_port()
    endpoint = f"tls/localhost:{port}"

    def client_config(name: str, tls: dict):
        return json_config(tmp_path / f"client-{name}.json5",
                           {"mode": "client", "transport": {"link": {"tls": tls}}})

    good = client_config("good", {"root_ca_certificate": str(certs.ca), "enable_mtls": True,
                                  "connect_certificate": str(certs.client_cert),
                                  "connect_private_key": str(certs.client_key)})
    refused = {
        "no client certificate": client_config("no-cert", {"root_ca_certificate": str(certs.ca)}),
        "self-signed certificate": client_config("stranger", {
            "root_ca_certificate": str(certs.ca), "enable_mtls": True,
            "connect_certificate": str(certs.stranger_cert),
            "connect_private_key": str(certs.stranger_key)}),
        "server not trusted": client_config("no-ca", {
            "enable_mtls": True, "connect_certificate": str(certs.client_cert),
            "connect_private_key": str(certs.client_key)}),
    }
    server = launch_server(endpoint, "--workers", "1", "--zenoh-config", str(config))
    try:
        with Client(connect=[endpoint], timeout=2.0, zenoh_config_file=good) as client:
            _served(client)
            assert client.info("planar3").dof == 3
        for reason, path in refused.items():
            with pytest.raises(ServiceUnavailable, match="cannot open a Zenoh session"):
                Client(connect=[endpoint], timeout=2.0, zenoh_config_file=path)
        with pytest.raises(ServiceUnavailable, match="cannot open a Zenoh session"):
            Client(connect=[f"tcp/localhost:{port}"], timeout=2.0)
        assert server.process.poll() is None
    finally:
        server.stop()
    assert stopped_counts(server)["solved"] == 1
    print(f"\nmutual TLS (certificates by {certs.tool}): the CA's client certificate is served; "
          f"{', '.join(refused)} and plain tcp/ get no session")


def test_access_control_lets_only_the_named_user_query(tmp_path):
    """Under configs/zenoh-acl.json5 the user "robot" is served (and cannot serve the key itself);
    "intruder" (a valid user/password of the dictionary, not named in the policy) gets no reply
    to solve, info or the liveliness query, and its queries never reach the service; without
    credentials there is no session."""
    config = _usrpwd_server_config("zenoh-acl.json5", tmp_path)
    robot = _credentials(tmp_path, "robot", USERS["robot"])
    intruder = _credentials(tmp_path, "intruder", USERS["intruder"])
    payload = request_from_problem(PROBLEM, seq=9).SerializeToString()
    with start_server("--workers", "1", "--zenoh-config", str(config)) as server:
        with Client(connect=[server.endpoint], timeout=2.0, zenoh_config_file=robot) as client:
            for _ in range(3):
                _served(client)
            assert client.info("planar3").dof == 3
            assert client.servers() == [server_id(server)]
        # the named user may query, not serve: its own queryable on the key is never reached
        with probe_session([server.endpoint], mode="client", config_file=str(robot)) as fake, \
                probe_session([server.endpoint], mode="client", config_file=str(robot)) as raw:
            impostor = fake.declare_queryable(
                "qpredund/solve", lambda query: query.reply(query.key_expr, b"bogus"),
                complete=True)
            time.sleep(0.3)  # let the declaration travel (and be dropped)
            got = replies(raw, "qpredund/solve", payload, timeout=2.0,
                          target=zenoh.QueryTarget.ALL)  # every queryable the query reaches
            assert [str(reply.replier_id.zid) for reply in got] == [server_zid(server)]
            assert pb.SolveResponse.FromString(got[0].ok.payload.to_bytes()).seq == 9
            impostor.undeclare()
        with Client(connect=[server.endpoint], timeout=1.0, zenoh_config_file=intruder) as client:
            with pytest.raises(NO_REPLY):
                client.solve(PROBLEM)
            with pytest.raises(NO_REPLY):
                client.info("planar3")
            assert client.servers(timeout=1.0) == []
        with probe_session([server.endpoint], mode="client", config_file=str(intruder)) as raw:
            assert replies(raw, "qpredund/solve", payload, timeout=1.0) == []
            assert replies(raw, "qpredund/robots/planar3/solve", b"", timeout=1.0) == []
        with pytest.raises(ServiceUnavailable, match="cannot open a Zenoh session"):
            Client(connect=[server.endpoint], timeout=2.0)
        server.stop()
    counts = stopped_counts(server)
    assert counts["solved"] == 4 and counts["invalid"] == 0, counts  # nothing of the intruder's


# -- who may publish a world -------------------------------------------------------------------

LAW = ReferenceLaw(1.5, 0.05, 0.3, "linear")
Q = [3.0, -1.4, 0.3]
BRANCH = [Circle([-0.6, 0.6], 0.1, id="branch")]
MOVED = [Circle([-1.2, 0.9], 0.1, id="branch")]
#: A server for the world tests: planar3, worlds kept 30 s (a loaded machine must not age them).
WORLD_SERVE = ('[worlds]\nmax_age = 30.0\n\n[[robots]]\nname = "planar3"\nkind = "planar"\n'
               'link_lengths = [1.0, 1.0, 1.0]\n')
ROUNDS = 3


def _world_request() -> pb.SolveRequest:
    request = model_request("planar3", Q, [0.1, 0.0], None, seq=5)
    law = request.references.from_obstacles
    law.d_influence, law.d_safe, law.v_max = LAW.d_influence, LAW.d_safe, LAW.v_max
    request.world = "canopy"
    return request


def _only_perception_publishes(endpoint: str, perception, controller, intruder, server) -> int:
    """Under an ACL example: perception's worlds are used; the controller's and the intruder's
    (newer stamps, the branch moved) never reach the server. Each round the outsiders publish
    first and perception second, and the round ends when the server took perception's, so an
    outsider's put that got through would show in the answers or in the counters of a later
    round. Returns how many worlds perception published (all of them accepted)."""
    expected = LAW(load_robot({"kind": "planar", "link_lengths": [1.0, 1.0, 1.0]}), Q,
                   BRANCH)["link1"]
    request = _world_request()
    with Client(connect=[endpoint], timeout=2.0, zenoh_config_file=controller) as robot, \
            Client(connect=[endpoint], timeout=2.0, zenoh_config_file=perception) as eyes, \
            Client(connect=[endpoint], timeout=1.0, zenoh_config_file=intruder) as outsider:
        publishers = [robot.world_publisher("canopy"), outsider.world_publisher("canopy")]
        eyes_publisher = eyes.world_publisher("canopy")
        published = 0
        for _ in range(1 + ROUNDS):
            if published:  # the outsiders, with stamps newer than perception's last one
                for publisher in publishers:
                    publisher.publish(MOVED)
            sent = eyes_publisher.publish(BRANCH)
            published += 1
            assert wait_until(lambda: _accepted(robot) >= published, 20.0), robot.worlds()
            response = robot.solve(request)
            assert (response.world_stamp, response.world_seq) == (sent.stamp, sent.seq)
            np.testing.assert_array_equal(response.references[0].velocity, expected)
        [info] = robot.worlds()
        assert (info.received, info.accepted, info.dropped, info.refused) == (
            published, published, 0, 0), info
        assert eyes.world_servers("canopy") == [server_id(server)]
        with pytest.raises(NO_REPLY):   # perception publishes worlds, it does not query
            eyes.solve(request)
        assert eyes.worlds(timeout=1.0) == [] and outsider.worlds(timeout=1.0) == []
    return published


def _accepted(client: Client) -> int:
    infos = client.worlds()
    return infos[0].accepted if infos else 0


def _world_counts(server) -> tuple[int, ...]:
    match = re.search(r"worlds: (\d+) received, (\d+) accepted, (\d+) dropped, (\d+) refused",
                      server.log)
    assert match, server.log[-2000:]
    return tuple(map(int, match.groups()))


def test_access_control_lets_only_perception_publish_worlds(tmp_path):
    """configs/zenoh-acl.json5: the user "perception" publishes the world the answers use; the
    controller "robot" and "intruder" (valid credentials, in no subject) publish newer worlds that
    never reach the server's world: the answers do not change and the server received nothing
    of theirs."""
    config = _usrpwd_server_config("zenoh-acl.json5", tmp_path)
    serve = tmp_path / "serve.toml"
    serve.write_text(WORLD_SERVE)
    users = {user: _credentials(tmp_path, user, USERS[user])
             for user in ("perception", "robot", "intruder")}
    with start_server("--workers", "1", "--zenoh-config", str(config), config=serve) as server:
        published = _only_perception_publishes(server.endpoint, users["perception"],
                                               users["robot"], users["intruder"], server)
        server.stop()
    assert _world_counts(server) == (published, published, 0, 0)
    print(f"\nACL: {published} worlds of perception received and used; "
          f"{2 * ROUNDS} newer ones of robot and intruder never arrived")


def test_access_control_over_tls_names_subjects_by_certificate(tmp_path, certificates):
    """configs/zenoh-acl-tls.json5: the same policy, subjects by the client certificate's common
    name: "perception" publishes, "robot" queries, "intruder" (a certificate of the same CA) is
    denied everything."""
    certs = certificates
    config = config_from_example("zenoh-acl-tls.json5", {
        "/etc/qpredund/tls/server.pem": str(certs.server_cert),
        "/etc/qpredund/tls/server.key": str(certs.server_key),
        "/etc/qpredund/tls/ca.pem": str(certs.ca)}, tmp_path / "server-acl-tls.json5")
    serve = tmp_path / "serve.toml"
    serve.write_text(WORLD_SERVE)

    def client_config(name: str):
        cert, key = certs.client(name)
        return json_config(tmp_path / f"client-{name}.json5", {
            "mode": "client", "transport": {"link": {"tls": {
                "root_ca_certificate": str(certs.ca), "enable_mtls": True,
                "connect_certificate": str(cert), "connect_private_key": str(key)}}}})

    endpoint = f"tls/localhost:{free_port()}"
    server = launch_server(endpoint, "--workers", "1", "--zenoh-config", str(config),
                           "--config", str(serve))
    try:
        published = _only_perception_publishes(endpoint, client_config("perception"),
                                               client_config("robot"), client_config("intruder"),
                                               server)
    finally:
        server.stop()
    assert _world_counts(server) == (published, published, 0, 0)
