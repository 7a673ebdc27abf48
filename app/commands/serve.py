"""Serve the dashboard and the REST API (uvicorn on 127.0.0.1:8000), with one run going.

Prints the dashboard's URL and the default run's; the 3D view (viser's client, one viser server
in this process bound to loopback) comes through the same port.
It runs in the foreground until Ctrl-C, which stops the server and every run it started (each
writes a final checkpoint).

Safe by default (docs/design.md, *Security and reliability*): only loopback host names are
accepted in ``Host`` unless ``--allow-host`` adds others; a token makes every API request need
it: give it as ``$QLAP_TOKEN`` or ``--token-file PATH`` (``--token`` works too, but other users
of the machine can read a command line with ``ps``).  Binding an address that is not loopback
without a token makes one up and prints it (``--no-token`` serves without, with a warning);
binding every address (``0.0.0.0``) also accepts this machine's host names and addresses, and
the printed URL uses its address, so it works as printed.
"""

from __future__ import annotations

import argparse
import dataclasses
import secrets
import socket
import sys
import threading
import time

from app.cli import CommandError, load_settings


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=8000, help="port to bind (default 8000)")
    parser.add_argument(
        "--db", default=None, help="SQLite log (default $QLAP_DB or ./data/qlap.db)"
    )
    parser.add_argument("--no-run", action="store_true", help="do not start the default run")
    parser.add_argument("--seed", type=int, default=0, help="seed of the default run (default 0)")
    parser.add_argument(
        "--steps", type=int, default=150_000, help="step budget of the default run (default 150000)"
    )
    parser.add_argument(
        "--token",
        default=None,
        help="secret every API request must carry (default $QLAP_TOKEN; made up when --host "
        "is not loopback); other users can read it with ps: prefer $QLAP_TOKEN or --token-file",
    )
    parser.add_argument(
        "--token-file",
        default=None,
        metavar="PATH",
        help="read the token from this file's first line (kept out of the command line)",
    )
    parser.add_argument(
        "--no-token",
        action="store_true",
        help="serve a non-loopback address without a token (anyone who can "
        "reach it can start processes)",
    )
    parser.add_argument(
        "--allow-host",
        action="append",
        default=[],
        metavar="NAME",
        help="a host name to accept in Host besides the loopback ones "
        "(repeatable; '*' accepts any; also $QLAP_ALLOWED_HOSTS)",
    )


def _check_log(path) -> None:
    """The log must be writable before the server starts: a clear error, not a traceback."""
    import sqlite3

    from app import db as runlog

    try:
        database = runlog.connect(path)
        try:
            runlog.ensure_schema(database)
            with database.atomic():  # a write that changes nothing, to be sure one works
                database.execute("update runs set id = id where 0")
        finally:
            database.close()
    except (sqlite3.Error, OSError) as error:
        raise CommandError(f"the log {path} cannot be written: {error}") from None


def run(args: argparse.Namespace) -> int:
    import uvicorn

    from app.main import create_app

    settings = secure(load_settings(args.db), args)
    if args.steps < 1:
        raise CommandError(f"--steps must be at least 1, not {args.steps}")
    _check_port(args.host, args.port)
    _check_log(settings.db_path)
    args.token = settings.token
    app = create_app(settings)
    config = uvicorn.Config(
        app, host=args.host, port=args.port, log_level="warning", timeout_graceful_shutdown=3
    )
    server = _make_server(config)
    threading.Thread(target=_announce, args=(server, app, args), daemon=True).start()
    server.run()
    return 0


def secure(settings, args: argparse.Namespace):
    """The settings with the token and allowed hosts of the command line; a non-loopback
    ``--host`` without a token gets a made-up one (printed) unless ``--no-token``.  Sets
    ``args.url_host``, the host the printed URLs name (one the server accepts)."""
    from app.api.guard import is_loopback

    token = args.token or _token_file(getattr(args, "token_file", None)) or settings.token
    if args.no_token and token:
        raise CommandError("give --token or --no-token, not both")
    hosts = list(settings.allowed_hosts) + list(args.allow_host)
    wildcard = args.host in ("0.0.0.0", "::", "")
    args.url_host = args.host
    if wildcard:
        names, addresses = machine_names()
        hosts += [n for n in names + addresses if n not in hosts]
        args.url_host = (addresses or names or ["127.0.0.1"])[0]
    elif not is_loopback(args.host):
        hosts.append(args.host.lower())
    if not is_loopback(args.host):
        if args.no_token:
            print(
                f"WARNING: serving {args.host} with no token: anyone who can reach this "
                "port can start and stop processes here",
                file=sys.stderr,
                flush=True,
            )
        elif not token:
            token = secrets.token_urlsafe(24)
            print(
                f"qlap serve: {args.host} is not a loopback address, so the API needs a "
                "token; made one up (give your own with QLAP_TOKEN or --token-file)",
                file=sys.stderr,
                flush=True,
            )
        if wildcard:
            print(
                f"qlap serve: accepting this machine's names and addresses in Host "
                f"({', '.join(h for h in hosts if h not in args.allow_host) or 'none found'}); "
                "add others with --allow-host NAME",
                file=sys.stderr,
                flush=True,
            )
    return dataclasses.replace(settings, token=token or None, allowed_hosts=tuple(hosts))


def _token_file(path: str | None) -> str | None:
    if path is None:
        return None
    try:
        with open(path, encoding="utf-8") as handle:
            token = handle.readline().strip()
    except OSError as error:
        raise CommandError(f"cannot read --token-file {path}: {error.strerror}") from None
    if not token:
        raise CommandError(f"--token-file {path} is empty")
    return token


def machine_names() -> tuple[list[str], list[str]]:
    """This machine's host names and its addresses (not loopback; IPv4 first, the one of
    the default route leading), as clients on the network may name it."""
    import ipaddress

    names = []
    for name in (socket.gethostname(), socket.getfqdn()):
        name = name.lower().rstrip(".")
        if name and name not in names and name != "localhost":
            names.append(name)
    found = []
    try:  # the address of the default route (no packet is sent)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.connect(("10.255.255.255", 1))
            found.append(probe.getsockname()[0])
    except OSError:
        pass
    for name in names:
        try:
            found += [info[4][0] for info in socket.getaddrinfo(name, None)]
        except OSError:
            pass
    addresses = []
    for text in found:
        try:
            address = ipaddress.ip_address(text.split("%", 1)[0])
        except ValueError:
            continue
        if not (address.is_loopback or address.is_unspecified or address.is_link_local):
            if str(address) not in addresses:
                addresses.append(str(address))
    addresses.sort(key=lambda a: ":" in a)
    return names, addresses


def url_host(host: str) -> str:
    """A host as a URL names it: an IPv6 address in brackets."""
    return f"[{host}]" if ":" in host else host


def _make_server(config):
    """uvicorn's server, telling the app to end its live-update streams on the first signal."""
    import uvicorn

    class Server(uvicorn.Server):
        def handle_exit(self, sig, frame) -> None:
            begin_closing = getattr(config.app.state, "begin_closing", None)
            if begin_closing is not None:
                begin_closing()
            super().handle_exit(sig, frame)

    return Server(config)


def _check_port(host: str, port: int) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError as error:
            raise CommandError(
                f"cannot bind {host}:{port} ({error.strerror}); choose another with --port"
            ) from None


def _announce(server, app, args: argparse.Namespace) -> None:
    while not server.started:
        if server.should_exit:
            return
        time.sleep(0.05)
    query = f"?token={args.token}" if args.token else ""
    base = f"http://{url_host(getattr(args, 'url_host', args.host))}:{args.port}"
    print(f"QLAP dashboard: {base}/{query}", flush=True)
    if args.no_run:
        return
    from app.runs.loop import RunConfig

    run_id = app.state.manager.start(RunConfig(seed=args.seed, steps=args.steps), name="default")
    print(f"run {run_id} started (seed {args.seed}, {args.steps} steps)", flush=True)
    separator = "&" if query else "?"
    print(
        f"watch run {run_id} (charts, 3D view): {base}/{query}{separator}run={run_id}",
        flush=True,
    )
