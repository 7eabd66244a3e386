"""The explorer's web server: strict JSON, 4xx for bad requests, offline assets, a clean Ctrl-C."""

import json
import re
import urllib.error
import urllib.request

import pytest

from bellkit.view.server import STATIC
from tests.view.conftest import Server

JSON = {"Content-Type": "application/json"}


class Answer:
    def __init__(self, status, headers, body):
        self.status_code, self.headers, self.content = status, headers, body
        self.text = body.decode()

    def json(self):
        return json.loads(self.text)


class Client:
    """A few requests to the live server (``bellkit view`` in a subprocess), with urllib."""

    def __init__(self, url):
        self.url = url.split("?")[0].rstrip("/")

    def request(self, method, path, content=None, json_body=None):
        if json_body is not None:
            content = json.dumps(json_body).encode()
        headers = {"Content-Type": "application/json"} if content is not None else {}
        req = urllib.request.Request(self.url + path, data=content, method=method, headers=headers)
        try:
            with urllib.request.urlopen(req, timeout=60) as r:
                return Answer(r.status, r.headers, r.read())
        except urllib.error.HTTPError as e:
            return Answer(e.code, e.headers, e.read())

    def get(self, path):
        return self.request("GET", path)

    def post(self, path, json=None, content=None):
        return self.request("POST", path, content=content, json_body=json)


@pytest.fixture(scope="module")
def client():
    srv = Server("gridworld-5x5")
    yield Client(srv.url)
    srv.stop()


def test_page_and_assets_are_served_from_the_package(client):
    page = client.get("/")
    assert page.status_code == 200 and "bellkit view" in page.text
    for asset in ("app.js", "app.css"):
        assert client.get(f"/static/{asset}").status_code == 200
    # offline: nothing is fetched from elsewhere (no CDN, no remote fonts)
    for path in STATIC.iterdir():
        assert not re.search(r"(src|href)=\"(https?:)?//", path.read_text()), path
        assert "@import" not in path.read_text()


def test_models_names_the_initial_model(client):
    data = client.get("/api/models").json()
    assert data["initial"] == "gridworld-5x5"
    assert "value_iteration" in data["methods"]


def test_plan_over_http_is_strict_json(client):
    r = client.post("/api/plan", json={"model": "robot-line", "record": True})
    assert r.status_code == 200 and r.headers["Content-Type"] == "application/json"
    json.loads(r.text, parse_constant=lambda name: pytest.fail(f"{name} in the answer"))
    assert r.json()["history"][2][0] == [pytest.approx(0.009), pytest.approx(0.891)]
    # the gambler's disallowed stakes are null, not -Infinity
    g = client.post("/api/plan", json={"model": "gambler"}).json()
    assert g["Q"][1][1] is None and g["allowed"][1][1] is False


@pytest.mark.parametrize(
    "path, body, status, field",
    [
        ("/api/plan", b'{"model": "robot-line", "gamma": 2}', 400, "gamma"),
        ("/api/plan", b'{"model": "robot-line", "gamma": NaN}', 400, None),
        ("/api/plan", b'{"model": "robot-line"', 400, None),
        ("/api/plan", b"[]", 400, None),
        ("/api/learn", b'{"model": "robot-line", "alpha": "count:2"}', 400, "alpha"),
        ("/api/bandit", b'{"policies": ["ucb:-1"]}', 400, "policies"),
        ("/api/solve", b"{}", 404, None),
    ],
)
def test_bad_requests_get_4xx_naming_the_field(client, path, body, status, field):
    r = client.post(path, content=body)
    assert r.status_code == status
    assert r.json()["field"] == field and r.json()["error"]


def test_wrong_method_and_unknown_paths(client):
    assert client.get("/api/plan").status_code == 405
    assert client.get("/api/nothing").status_code == 404
    assert client.get("/nothing").status_code == 404


def test_server_survives_bad_requests_and_stops_cleanly_on_ctrl_c():
    srv = Server("robot-line")
    assert "?model=robot-line" in srv.url
    base = srv.url.split("?")[0]
    for body in (b"{", b'{"model": 1}', b'{"model": "robot-line", "rewards": [[1e400, 0]]}', b"\xff"):
        request = urllib.request.Request(base + "api/plan", data=body, method="POST", headers=JSON)
        with pytest.raises(urllib.error.HTTPError) as info:
            urllib.request.urlopen(request, timeout=30)
        assert info.value.code == 400
    ok = urllib.request.urlopen(
        urllib.request.Request(
            base + "api/plan", data=b'{"model": "robot-line"}', method="POST", headers=JSON
        ),
        timeout=30,
    )
    assert json.load(ok)["policy"][1] == "right"
    code, err = srv.stop()
    assert code == 0, err
    assert "Traceback" not in err and err.strip().endswith("bellkit view: stopped")


def test_cli_refuses_a_bad_model_and_a_taken_port(tmp_path):
    import socket

    from bellkit.cli.main import main

    assert main(["view", "nope", "--no-browser"]) == 2
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["view", "--no-browser", "--port", str(port)]) == 2
    assert main(["view", "--no-browser", "--port", "70000"]) == 2
