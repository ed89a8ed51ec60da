"""Request bodies are bounded and authenticated before the server reads them
(backend.core.request_guard).

The first tests run a real uvicorn, as ``backseat serve`` does, with its temporary directory
(TMPDIR) of its own, and POST over a raw socket so the client never holds the body in memory:
an anonymous 200 MB upload must be answered 401 while the server's memory stays flat and no
temporary file is ever opened in that directory (Starlette's spool files are unlinked at once,
so the test watches the server's open files, not just the directory listing). The others run
in-process with small limits to cover the counting of bodies without a Content-Length."""

from __future__ import annotations

import json
import os
import select
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from backend.core.config import Settings
from backend.db import write_session
from backend.main import create_app
from backend.migrate import upgrade
from backend.models import Role
from backend.services import users
from tests.conftest import ROOT, free_port

MB = 1024**2
BOUNDARY = "b0undary"
PART_HEAD = (
    f'--{BOUNDARY}\r\nContent-Disposition: form-data; name="file"; filename="big.csv"\r\n'
    "Content-Type: text/csv\r\n\r\n"
).encode()
PART_TAIL = f"\r\n--{BOUNDARY}--\r\n".encode()


@dataclass
class Server:
    port: int
    proc: subprocess.Popen[bytes]
    spool: Path
    token: str
    project_id: int
    seen_spooled: set[str] = field(default_factory=set)

    def rss_mb(self) -> float:
        status = Path(f"/proc/{self.proc.pid}/status").read_text()
        return int(next(line for line in status.splitlines() if line.startswith("VmRSS")).split()[1]) / 1024

    def open_spool_files(self) -> list[str]:
        out = []
        for fd in os.listdir(f"/proc/{self.proc.pid}/fd"):
            try:
                target = os.readlink(f"/proc/{self.proc.pid}/fd/{fd}")
            except OSError:
                continue
            if target.startswith(str(self.spool)):
                out.append(target)
        return out


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    if not Path("/proc/self/fd").is_dir():
        pytest.skip("needs /proc to watch the server's memory and open files")
    tmp = tmp_path_factory.mktemp("bodies")
    spool = tmp / "spool"
    spool.mkdir()
    url = f"sqlite:///{tmp / 'db.sqlite'}"
    upgrade(url)
    settings = Settings(env="test", data_dir=tmp / "var", database_url=url, storage_url=str(tmp / "storage"))
    app = create_app(settings)
    with write_session(app.state.engine) as db:
        admin = users.create_user(db, username="root", password="long password", role=Role.admin)
        token, _ = users.create_api_token(db, user=admin, name="t", expires_in_days=1, settings=settings)
    app.state.engine.dispose()
    env = dict(
        os.environ,
        BACKSEAT_ENV="test",
        BACKSEAT_DATA_DIR=str(tmp / "var"),
        BACKSEAT_DATABASE_URL=url,
        BACKSEAT_STORAGE_URL=str(tmp / "storage"),
        BACKSEAT_LOG_LEVEL="WARNING",
        TMPDIR=str(spool),  # where Starlette spools multipart files and the route makes its folder
    )
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "uvicorn", "backend.main:app", "--port", str(port), "--log-level", "warning"],
        cwd=ROOT,
        env=env,
    )
    try:
        for _ in range(150):
            try:
                urllib.request.urlopen(f"http://127.0.0.1:{port}/api/health", timeout=2)
                break
            except OSError:
                if proc.poll() is not None:
                    pytest.fail("uvicorn exited at start")
                time.sleep(0.2)
        req = urllib.request.Request(
            f"http://127.0.0.1:{port}/api/projects",
            data=json.dumps({"name": "P"}).encode(),
            headers={"Authorization": f"Bearer {token}", "Content-Type": "application/json"},
        )
        project_id = json.load(urllib.request.urlopen(req, timeout=10))["id"]
        yield Server(port=port, proc=proc, spool=spool, token=token, project_id=project_id)
    finally:
        proc.terminate()
        proc.wait(10)


def raw_upload(
    srv: Server,
    size: int,
    *,
    headers: dict[str, str] | None = None,
    chunked: bool = False,
    expect: bool = False,
    declared: int | None = None,
) -> tuple[int, dict[str, object], int]:
    """POST a valid multipart body of ``size`` bytes (one file of zeros) to the upload route
    over a raw socket, as a client that streams would; stop sending as soon as the server
    answers. Returns (status, JSON body, bytes sent). The server is watched meanwhile."""
    sock = socket.create_connection(("127.0.0.1", srv.port), timeout=30)
    lines = [
        f"POST /api/projects/{srv.project_id}/drives HTTP/1.1",
        "Host: 127.0.0.1",
        f"Content-Type: multipart/form-data; boundary={BOUNDARY}",
        *(f"{k}: {v}" for k, v in (headers or {}).items()),
        "Transfer-Encoding: chunked" if chunked else f"Content-Length: {declared or size}",
        *(["Expect: 100-continue"] if expect else []),
    ]
    sock.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
    stop = threading.Event()

    def watch() -> None:
        while not stop.is_set():
            srv.seen_spooled.update(srv.open_spool_files())
            time.sleep(0.02)

    watcher = threading.Thread(target=watch)
    watcher.start()
    try:
        sent, got = _send_body(sock, size, chunked=chunked, wait_for_continue=expect)
        got += _read_response(sock, got)
    finally:
        stop.set()
        watcher.join()
        sock.close()
    head, _, body = got.partition(b"\r\n\r\n")
    return int(head.split(b" ")[1]), json.loads(body), sent


def _frame(data: bytes, chunked: bool) -> bytes:
    return f"{len(data):x}\r\n".encode() + data + b"\r\n" if chunked else data


def _send_body(
    sock: socket.socket, size: int, *, chunked: bool, wait_for_continue: bool
) -> tuple[int, bytes]:
    if wait_for_continue:
        ready, _, _ = select.select([sock], [], [], 30)
        first = sock.recv(65536) if ready else b""
        if not first.startswith(b"HTTP/1.1 100"):
            return 0, first  # answered without asking for the body
    pieces = [PART_HEAD] + [b"\0" * MB] * ((size - len(PART_HEAD) - len(PART_TAIL)) // MB)
    rest = size - sum(map(len, pieces)) - len(PART_TAIL)
    pieces += [b"\0" * rest, PART_TAIL]
    sock.setblocking(False)
    sent = 0
    try:
        for piece in pieces:
            data = memoryview(_frame(piece, chunked))
            while data:
                readable, writable, _ = select.select([sock], [sock], [], 30)
                if readable:  # the server answered: stop sending
                    return sent, b""
                if writable:
                    try:
                        data = data[sock.send(data) :]
                    except BlockingIOError:
                        continue
            sent += len(piece)
        if chunked:
            sock.sendall(b"0\r\n\r\n")
    except (BrokenPipeError, ConnectionResetError):
        pass  # the server closed the connection: read its answer
    finally:
        sock.setblocking(True)
    return sent, b""


def _read_response(sock: socket.socket, got: bytes) -> bytes:
    out = b""
    while True:
        head, sep, body = (got + out).partition(b"\r\n\r\n")
        if sep:
            length = next(
                (
                    int(line.split(b":")[1])
                    for line in head.split(b"\r\n")
                    if line.lower().startswith(b"content-length:")
                ),
                None,
            )
            if length is not None and len(body) >= length:
                return out
        try:
            more = sock.recv(65536)
        except ConnectionResetError:
            return out
        if not more:
            return out
        out += more


@pytest.mark.parametrize("how", ["content-length", "expect-100-continue", "chunked"])
def test_an_anonymous_200_mb_upload_is_refused_before_a_byte_is_stored(server, how):
    before = server.rss_mb()
    server.seen_spooled.clear()
    status, body, sent = raw_upload(
        server, 200 * MB, chunked=how == "chunked", expect=how == "expect-100-continue"
    )
    assert status == 401, body
    assert body["error"]["code"] == "unauthorized"
    # The server answered before taking the body: at most what the sockets' buffers held.
    assert sent < 50 * MB
    assert server.rss_mb() - before < 20, "the server's memory grew with the body"
    assert not server.seen_spooled, f"the server opened temporary files: {server.seen_spooled}"
    assert not list(server.spool.iterdir())


def test_a_forged_session_cookie_is_refused_before_the_body_too(server):
    server.seen_spooled.clear()
    status, body, sent = raw_upload(
        server, 200 * MB, headers={"Cookie": "backseat_session=forged", "X-CSRF-Token": "x"}
    )
    assert status == 401 and "session" in str(body["error"]["message"])
    assert sent < 50 * MB and not server.seen_spooled


def test_an_authenticated_upload_over_the_limit_is_a_413_before_it_is_read(server):
    server.seen_spooled.clear()
    limit = Settings().max_upload_bytes
    status, body, sent = raw_upload(
        server, 8 * MB, headers={"Authorization": f"Bearer {server.token}"}, declared=limit + 1
    )
    assert status == 413
    assert body["error"]["code"] == "too_large" and "4 GiB" in str(body["error"]["message"])
    assert sent < 50 * MB and not server.seen_spooled


# In-process: the same middleware with small limits.


@pytest.fixture
def small(tmp_path: Path) -> Iterator[tuple[TestClient, dict[str, str], Path]]:
    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    upgrade(url)
    settings = Settings(
        env="test",
        data_dir=tmp_path / "var",
        database_url=url,
        storage_url=str(tmp_path / "storage"),
        max_upload_bytes=1 * MB,
        max_body_bytes=64 * 1024,
    )
    app = create_app(settings)
    with write_session(app.state.engine) as db:
        admin = users.create_user(db, username="root", password="long password", role=Role.admin)
        token, _ = users.create_api_token(db, user=admin, name="t", settings=settings)
    with TestClient(app, base_url="https://testserver") as client:
        auth = {"Authorization": f"Bearer {token}"}
        assert client.post("/api/projects", json={"name": "P"}, headers=auth).status_code == 201
        yield client, auth, tmp_path
    app.state.engine.dispose()


def _stream(total: int, piece: int = 64 * 1024) -> Iterator[bytes]:
    yield PART_HEAD
    for _ in range(total // piece):
        yield b"\0" * piece
    yield PART_TAIL


def test_a_body_without_content_length_is_stopped_at_the_limit(small):
    client, auth, _ = small
    read = 0

    def counted() -> Iterator[bytes]:
        nonlocal read
        for piece in _stream(4 * MB):
            read += len(piece)
            yield piece

    headers = {**auth, "Content-Type": f"multipart/form-data; boundary={BOUNDARY}"}
    r = client.post("/api/projects/1/drives", content=counted(), headers=headers)
    assert "content-length" not in {k.lower() for k in r.request.headers}
    assert r.status_code == 413, r.text
    assert r.json()["error"] == {
        "code": "too_large",
        "message": "the request body is over this route's limit of 1 MiB",
        "details": [],
    }


def test_json_routes_have_their_own_smaller_limit(small):
    client, auth, _ = small
    r = client.post("/api/projects", content=b'{"name": "' + b"x" * 100_000 + b'"}', headers=auth)
    assert r.status_code == 413 and "64 KiB" in r.json()["error"]["message"]
    # Under the limit the route answers as before.
    assert client.post("/api/projects", json={"name": "Q"}, headers=auth).status_code == 201


def test_login_takes_a_body_without_credentials_but_not_a_large_one(small):
    client, _, _ = small
    r = client.post("/api/auth/login", json={"username": "root", "password": "long password"})
    assert r.status_code == 200
    r = client.post("/api/auth/login", content=b"x" * 100_000, headers={"Content-Type": "application/json"})
    assert r.status_code == 413


def test_a_cookie_login_without_the_csrf_header_is_refused_before_the_body(small):
    client, _, _ = small
    assert (
        client.post("/api/auth/login", json={"username": "root", "password": "long password"}).status_code
        == 200
    )
    r = client.post(
        "/api/projects/1/drives",
        content=_stream(512 * 1024),
        headers={"Content-Type": f"multipart/form-data; boundary={BOUNDARY}"},
    )
    assert r.status_code == 403 and r.json()["error"]["code"] == "csrf_failed"


def test_every_route_has_a_policy_and_the_upload_routes_take_files(small):
    from backend.core.request_guard import route_policies

    client, _, _ = small
    policies = {
        (m, r.path): p for r, p in route_policies(client.app) for m in (getattr(r, "methods", None) or ())
    }
    documented = {(m.upper(), path) for path, ops in client.app.openapi()["paths"].items() for m in ops}
    assert documented <= set(policies)
    assert not policies[("POST", "/api/auth/login")].needs_login
    assert policies[("POST", "/api/projects/{project_id}/drives")].takes_files
    assert policies[("POST", "/api/drives/{drive_id}/labels/import")].takes_files
    public = {key for key in documented if not policies[key].needs_login}
    assert public == {("POST", "/api/auth/login"), ("GET", "/api/health")}


def test_small_and_large_anonymous_json_bodies_get_the_same_401(small):
    client, _, _ = small
    tiny = client.post("/api/projects", json={"name": "x"})  # read, then refused by the route
    large = client.post("/api/projects", json={"name": "x" * 100_000})  # refused unread
    assert tiny.status_code == large.status_code == 401
    assert tiny.json()["error"]["message"] == large.json()["error"]["message"]


def test_a_database_outage_during_the_early_check_is_a_503_not_a_500(small, tmp_path):
    from backend.db import make_engine

    client, auth, _ = small
    app = client.app
    working = app.state.engine
    app.state.engine = make_engine(f"sqlite:///{tmp_path / 'missing' / 'db.sqlite'}")  # cannot be opened
    try:
        r = client.post(
            "/api/projects/1/drives",
            content=_stream(128 * 1024),
            headers={**auth, "Content-Type": f"multipart/form-data; boundary={BOUNDARY}"},
        )
    finally:
        app.state.engine.dispose()
        app.state.engine = working
    assert r.status_code == 503 and r.headers["Retry-After"]
    assert r.json()["error"]["code"] == "database_unavailable"
