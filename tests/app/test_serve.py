"""``qlap serve`` as a user runs it: URLs printed, Ctrl-C stops everything, no orphans."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import urllib.request

from app import db as runlog
from app.runs.processes import pid_alive


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def read_lines_until(process, marker: str, timeout: float) -> list[str]:
    lines: list[str] = []
    done = threading.Event()

    def reader() -> None:
        for line in process.stdout:
            lines.append(line)
            if marker in line:
                done.set()

    threading.Thread(target=reader, daemon=True).start()
    assert done.wait(timeout), "".join(lines)
    return lines


def test_serve_prints_urls_and_ctrl_c_leaves_no_orphans_with_a_live_stream_open(tmp_path, wait_for):
    port = free_port()
    env = {**os.environ, "QLAP_LOG_EVERY": "200", "PYTHONUNBUFFERED": "1"}
    server = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "app.cli",
            "serve",
            "--port",
            str(port),
            "--db",
            str(tmp_path / "qlap.db"),
            "--steps",
            "10000000",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
        start_new_session=True,
    )
    try:
        lines = read_lines_until(server, "3D view", timeout=90)
        assert f"QLAP dashboard: http://127.0.0.1:{port}/\n" in lines
        assert (
            f"watch run 1 (charts, 3D view): http://127.0.0.1:{port}/?run=1\n" in lines
        )  # one port: the 3D view comes through it too
        stream = urllib.request.urlopen(f"http://127.0.0.1:{port}/api/runs/1/events", timeout=30)
        first_events = [stream.readline() for _ in range(4)]
        assert any(line.startswith(b"event: ") for line in first_events), first_events
        database = runlog.connect(tmp_path / "qlap.db", readonly=True)
        # the worker records its pid once it has started (a second or so after its row)
        worker_pid = wait_for(lambda: runlog.get_run(database, 1)["pid"], timeout=60)
        os.killpg(server.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
        server.wait()  # Ctrl-C ends it (the test's timeout otherwise)
    finally:
        if server.poll() is None:
            os.killpg(server.pid, signal.SIGKILL)
    assert server.returncode == 130  # 128 + SIGINT, as a shell reports a Ctrl-C
    assert not pid_alive(worker_pid)
    assert runlog.get_run(database, 1)["status"] == "stopped"


def test_serve_on_a_busy_port_is_a_one_line_error(tmp_path, capsys):
    from app.cli import main

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        assert main(["serve", "--port", str(port), "--db", str(tmp_path / "q.db")]) == 2
    error = capsys.readouterr().err
    assert error.startswith(f"qlap serve: error: cannot bind 127.0.0.1:{port} (")
    assert error.endswith("choose another with --port\n")


def test_serve_rejects_a_bad_step_budget(tmp_path, capsys):
    from app.cli import main

    assert main(["serve", "--steps", "0", "--db", str(tmp_path / "q.db")]) == 2
    assert capsys.readouterr().err == "qlap serve: error: --steps must be at least 1, not 0\n"


def test_the_url_printed_for_every_address_works_as_printed(tmp_path):
    """``qlap serve --host 0.0.0.0`` prints a URL naming this machine (its address), with
    the token it made up; opened as printed it logs in and serves the dashboard and the
    API, also by the machine's host name."""
    import http.cookiejar
    import re

    from app.commands.serve import machine_names

    port = free_port()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    env.pop("QLAP_TOKEN", None)
    server = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "serve", "--host", "0.0.0.0", "--port", str(port)]
        + ["--db", str(tmp_path / "qlap.db"), "--no-run"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=env,
        start_new_session=True,
    )
    try:
        lines = read_lines_until(server, "QLAP dashboard:", timeout=120)
        url = re.search(r"QLAP dashboard: (\S+)", "".join(lines)).group(1)
        names, addresses = machine_names()
        host = (addresses or names)[0]
        assert re.fullmatch(rf"http://{re.escape(host)}:{port}/\?token=[\w-]{{30,}}", url)
        cookies = http.cookiejar.CookieJar()
        browser = urllib.request.build_opener(urllib.request.HTTPCookieProcessor(cookies))
        with browser.open(url, timeout=30) as page:  # 303 to / with the cookie, then the page
            assert page.status == 200
            assert "QLAP" in page.read().decode()
        with browser.open(f"http://{host}:{port}/api/runs", timeout=30) as api:
            assert (api.status, api.read()) == (200, b"[]")
        for name in names:
            request = urllib.request.Request(f"http://{host}:{port}/api/health")
            request.add_header("Host", f"{name}:{port}")
            with browser.open(request, timeout=30) as health:
                assert health.status == 200
    finally:
        os.killpg(server.pid, signal.SIGINT)
        server.wait(60)
