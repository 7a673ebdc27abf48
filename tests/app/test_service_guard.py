"""Safe by default (app/api/guard.py): Host and Origin checks, JSON-only
bodies, the 1 MB body limit and the token, each with the answer a client gets."""

from __future__ import annotations

import argparse
import dataclasses

import pytest
from fastapi.testclient import TestClient

EVIL = "http://evil.example"


@pytest.fixture
def guarded(app_settings):
    """``guarded(**settings) -> TestClient`` on 127.0.0.1 (no 'testserver' allowance)."""
    from app.main import create_app

    clients = []

    def make(**changes):
        settings = dataclasses.replace(app_settings, **{"allowed_hosts": (), **changes})
        client = TestClient(create_app(settings), base_url="http://127.0.0.1:8000")
        clients.append(client.__enter__())
        return client

    yield make
    for client in clients:
        client.__exit__(None, None, None)


@pytest.mark.parametrize(
    "host",
    [
        "127.0.0.1:8000",
        "localhost:8000",
        "[::1]:8000",
        "localhost",
        "app.localhost:8000",
        "127.0.0.2",
    ],
)
def test_loopback_hosts_are_served(guarded, host):
    assert guarded().get("/api/runs", headers={"Host": host}).status_code == 200


@pytest.mark.parametrize(
    "host",
    [
        "evil.example",
        "evil.example:8000",
        "10.0.0.5",
        "",
        "localhost:8000@evil.example",
        "127.0.0.1:8000@evil.example",
        "localhost@evil.example",
        "localhost:8000/evil.example",
        "localhost:evil.example",
        "localhost:8000:8000",
        "localhost:99999",
        "localhost evil.example",
        "::1",
        "[::1]evil.example",
        "[::1",
        "[evil.example]:8000",
        "127.0.0.1%2f.evil.example",
    ],
)
def test_other_hosts_are_400_dns_rebinding_finds_nothing(guarded, host):
    response = guarded().get("/api/runs", headers={"Host": host})
    assert response.status_code == 400
    assert response.json() == {
        "detail": "this Host is not allowed; serve with --allow-host NAME "
        "(or QLAP_ALLOWED_HOSTS) to accept it"
    }


def test_configured_hosts_are_served(guarded):
    client = guarded(allowed_hosts=("lab.example",))
    assert client.get("/api/runs", headers={"Host": "lab.example:8000"}).status_code == 200
    assert client.get("/api/runs", headers={"Host": "other.example"}).status_code == 400
    anyone = guarded(allowed_hosts=("*",))
    assert anyone.get("/api/runs", headers={"Host": "other.example"}).status_code == 200


@pytest.mark.parametrize(
    ("method", "path"),
    [
        ("POST", "/api/runs/1/stop"),
        ("POST", "/api/runs/1/resume"),
        ("DELETE", "/api/runs/1"),
        ("POST", "/api/runs"),
        ("POST", "/api/studies"),
        ("POST", "/api/studies/1/stop"),
        ("POST", "/api/studies/1/resume"),
    ],
)
def test_a_foreign_origin_cannot_change_anything(guarded, app_settings, method, path):
    from app.db import RunLog

    log = RunLog(app_settings.db_path)
    run_id = log.create_run({"steps": 10})
    log.close()
    client = guarded()
    response = client.request(
        method,
        path,
        headers={"Origin": EVIL, "Content-Type": "application/x-www-form-urlencoded"},
        content=b"",
    )
    assert response.status_code == 403
    assert response.json()["detail"].startswith("cross-origin request refused")
    assert client.get(f"/api/runs/{run_id}").json()["status"] == "created"
    assert [r["id"] for r in client.get("/api/runs").json()] == [run_id]


def test_same_origin_and_originless_requests_pass_the_guard(guarded):
    client = guarded()
    same = client.post("/api/runs/999/stop", headers={"Origin": "http://127.0.0.1:8000"})
    assert same.status_code == 404  # past the guard: the run is unknown
    assert client.post("/api/runs/999/stop").status_code == 404  # curl sends no Origin
    for origin in ("null", "http://127.0.0.1:9999", "http://localhost:8000"):
        assert client.post("/api/runs/999/stop", headers={"Origin": origin}).status_code == 403
    default_port = client.post(
        "/api/runs/999/stop", headers={"Origin": "http://127.0.0.1", "Host": "127.0.0.1:80"}
    )
    assert default_port.status_code == 404  # :80 is http's own port
    site = client.post("/api/runs/999/stop", headers={"Sec-Fetch-Site": "cross-site"})
    assert (site.status_code, site.json()) == (403, {"detail": "cross-site request refused"})


@pytest.mark.parametrize(
    "origin",
    [
        "https://127.0.0.1:8000",  # another scheme: another origin
        "ws://127.0.0.1:8000",
        "http://127.0.0.1",  # port 80, not 8000
        "http://127.0.0.1:8000/",
        "http://127.0.0.1:8000/path",
        "http://user@127.0.0.1:8000",
        "http://127.0.0.1:8000@evil.example",
        "http://127.0.0.1:8000.evil.example",
        "http://127.0.0.1:08000x",
        "HTTP://evil.example:8000",
        "",
    ],
)
def test_the_origin_must_match_in_scheme_host_and_port(guarded, origin):
    response = guarded().post("/api/runs/999/stop", headers={"Origin": origin})
    assert response.status_code == 403
    assert response.json()["detail"].startswith("cross-origin request refused")


def test_parse_host_reads_only_host_and_port():
    from app.api.guard import origin_of, parse_host

    assert parse_host("LocalHost:8000") == ("localhost", 8000)
    assert parse_host("[::1]:8000") == ("::1", 8000)
    assert parse_host("[0:0::1]") == ("::1", None)
    assert parse_host("lab.example.") == ("lab.example", None)
    assert parse_host("localhost:8000@evil.example") is None
    assert parse_host("localhost:0") is None
    assert origin_of("http://127.0.0.1:8000") == ("http", "127.0.0.1", 8000)
    assert origin_of("https://lab.example") == ("https", "lab.example", 443)
    assert origin_of("http://127.0.0.1:8000@evil.example") is None


@pytest.mark.parametrize(
    "kind", ["application/x-www-form-urlencoded", "text/plain", "multipart/form-data; boundary=x"]
)
def test_state_changing_bodies_must_be_json(guarded, kind):
    response = guarded().post("/api/runs", content=b'{"steps": 5}', headers={"Content-Type": kind})
    assert response.status_code == 415
    assert response.json() == {
        "detail": "request bodies must be JSON (Content-Type: application/json)"
    }


def test_a_body_over_1_mb_is_413_before_it_is_parsed(guarded):
    client = guarded()
    big = b'{"name": "' + b"x" * 1_000_001 + b'"}'
    declared = client.post("/api/runs", content=big, headers={"Content-Type": "application/json"})
    assert declared.status_code == 413
    assert declared.json() == {"detail": "the request body is larger than 1000000 bytes"}

    def chunks():
        for _ in range(11):
            yield b" " * 100_000

    chunked = client.post(
        "/api/runs", content=chunks(), headers={"Content-Type": "application/json"}
    )
    assert chunked.status_code == 413
    assert client.get("/api/runs").json() == []


def test_the_token_guards_the_api_and_the_dashboard_gets_it_as_a_cookie(guarded):
    client = guarded(token="s3cret")
    refused = client.get("/api/runs")
    assert refused.status_code == 401
    assert refused.headers["www-authenticate"] == "Bearer"
    assert refused.json()["detail"].startswith("this server needs its token")
    assert client.get("/api/runs", headers={"Authorization": "Bearer nope"}).status_code == 401
    assert client.get("/api/runs", headers={"Authorization": "Bearer s3cret"}).status_code == 200
    assert client.get("/").status_code == 200  # the page itself holds nothing
    assert client.get("/?token=wrong", follow_redirects=False).status_code == 401
    login = client.get("/?token=s3cret", follow_redirects=False)
    assert (login.status_code, login.headers["location"]) == (303, "/")
    cookie = login.headers["set-cookie"]
    assert cookie.startswith("qlap_token=s3cret;")
    assert "HttpOnly" in cookie and "SameSite=strict" in cookie
    assert client.get("/api/runs").status_code == 200  # the cookie, as the dashboard sends it


def test_serve_makes_up_a_token_for_a_non_loopback_address(capsys):
    from app.commands.serve import machine_names, secure
    from app.settings import Settings

    def args(host, **extra):
        values = {"host": host, "token": None, "no_token": False, "allow_host": []}
        return argparse.Namespace(**{**values, **extra})

    names, addresses = machine_names()
    local = secure(Settings(), args("127.0.0.1"))
    assert (local.token, local.allowed_hosts) == (None, ())
    wide_args = args("0.0.0.0", allow_host=["lab.example"])
    wide = secure(Settings(), wide_args)
    assert len(wide.token) >= 30
    assert wide.allowed_hosts == ("lab.example", *names, *addresses)
    assert wide_args.url_host == (addresses or names)[0]  # the printed URL names the machine
    err = capsys.readouterr().err
    assert "is not a loopback address, so the API needs a token" in err
    assert "accepting this machine's names and addresses in Host" in err
    given_args = args("192.168.1.20", token="mine")
    given = secure(Settings(), given_args)
    assert (given.token, given.allowed_hosts) == ("mine", ("192.168.1.20",))
    assert given_args.url_host == "192.168.1.20"
    bare = secure(Settings(), args("0.0.0.0", no_token=True))
    assert bare.token is None
    assert capsys.readouterr().err.startswith("WARNING: serving 0.0.0.0 with no token")


def test_the_token_may_come_from_a_file_or_the_environment(tmp_path, capsys):
    from app.cli import CommandError
    from app.commands.serve import secure
    from app.settings import Settings

    def args(**extra):
        values = {"host": "127.0.0.1", "token": None, "no_token": False, "allow_host": []}
        return argparse.Namespace(**{**values, **extra})

    secret = tmp_path / "token"
    secret.write_text("from-a-file\nignored\n")
    assert secure(Settings(), args(token_file=str(secret))).token == "from-a-file"
    assert secure(Settings(token="from-env"), args()).token == "from-env"
    (tmp_path / "empty").write_text("\n")
    with pytest.raises(CommandError, match="is empty"):
        secure(Settings(), args(token_file=str(tmp_path / "empty")))
    with pytest.raises(CommandError, match="cannot read --token-file"):
        secure(Settings(), args(token_file=str(tmp_path / "missing")))


def test_the_login_keeps_the_rest_of_the_address(guarded):
    login = guarded(token="s3cret").get("/?token=s3cret&run=5", follow_redirects=False)
    assert (login.status_code, login.headers["location"]) == (303, "/?run=5")
