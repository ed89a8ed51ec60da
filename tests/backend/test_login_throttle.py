"""Login throttling that an attacker cannot turn against a user (backend.services.login_throttle):
per (username, client address) with doubling waits, a ceiling per address over every username,
and the same answers and cost for usernames that do not exist. Client addresses are set the
way the ASGI server reports them (TestClient's ``client``)."""

from __future__ import annotations

import statistics
import threading
import time
from datetime import timedelta
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import update

from backend.core import security
from backend.core.config import Settings
from backend.models import LoginThrottle, Role, utcnow
from backend.services.login_throttle import client_address

ATTACKER = ("203.0.113.9", 4000)
OWNER = ("198.51.100.7", 5000)


@pytest.fixture
def settings(database_url: str, tmp_path: Path) -> Settings:
    return Settings(
        env="test",
        data_dir=tmp_path / "var",
        database_url=database_url,
        storage_url=str(tmp_path / "storage"),
        login_max_failures=3,
        login_lock_seconds=60,
        login_max_lock_seconds=200,
        login_address_max_failures=8,
    )


@pytest.fixture
def client_at(app):  # type: ignore[no-untyped-def]
    clients: list[TestClient] = []

    def make(address: tuple[str, int]) -> TestClient:
        c = TestClient(app, base_url="https://testserver", client=address)
        clients.append(c)
        return c

    yield make
    for c in clients:
        c.close()


def login(c: TestClient, username: str, password: str) -> tuple[int, dict[str, object], str | None]:
    r = c.post("/api/auth/login", json={"username": username, "password": password})
    return r.status_code, r.json(), r.headers.get("Retry-After")


def unlock(db, client: tuple[str, int]) -> None:  # type: ignore[no-untyped-def]
    """Let the current lock-out of this address run out, as waiting would."""
    db.execute(
        update(LoginThrottle)
        .where(LoginThrottle.key.contains(client_address(client[0])))
        .values(blocked_until=utcnow() - timedelta(seconds=1))
    )
    db.commit()


def test_hammering_an_account_locks_out_the_attacker_not_the_owner(client_at, make_user, settings):
    make_user("ann")
    attacker, owner = client_at(ATTACKER), client_at(OWNER)
    for _ in range(settings.login_max_failures):
        assert login(attacker, "ann", "guess")[0] == 401
    status, body, retry = login(attacker, "ann", "correct horse")
    assert status == 429 and retry is not None and int(retry) > 0
    assert body["error"]["code"] == "rate_limited"  # type: ignore[index]
    # Meanwhile the owner, from their own address, logs in.
    assert login(owner, "ann", "correct horse")[0] == 200
    # ... and the attacker is still locked out.
    assert login(attacker, "ann", "correct horse")[0] == 429


def test_each_further_failure_doubles_the_wait_up_to_the_maximum(client_at, make_user, settings, db):
    make_user("ann")
    attacker = client_at(ATTACKER)
    for _ in range(settings.login_max_failures - 1):
        assert login(attacker, "ann", "guess")[0] == 401
    waits = []
    for _ in range(4):
        assert login(attacker, "ann", "guess")[0] == 401  # the failure that (re)locks
        status, _, retry = login(attacker, "ann", "guess")
        assert status == 429
        waits.append(int(retry or 0))
        unlock(db, ATTACKER)
    expected = [60, 120, 200, 200]  # doubling, then the 200 s cap
    assert all(e - 5 < w <= e for w, e in zip(waits, expected, strict=True)), waits


def test_a_success_clears_the_count_of_its_own_pair(client_at, make_user, settings):
    make_user("ann")
    c = client_at(ATTACKER)
    for _ in range(2):
        for _ in range(settings.login_max_failures - 1):
            assert login(c, "ann", "typo")[0] == 401
        assert login(c, "ann", "correct horse")[0] == 200


def test_one_address_guessing_many_usernames_hits_the_address_ceiling(client_at, make_user, settings):
    make_user("ann")
    attacker, owner = client_at(ATTACKER), client_at(OWNER)
    # One guess per username: no (username, address) pair is ever locked.
    for k in range(settings.login_address_max_failures):
        assert login(attacker, f"user{k}", "guess")[0] == 401
    status, _, retry = login(attacker, "ann", "correct horse")
    assert status == 429 and int(retry or 0) > 0
    assert login(owner, "ann", "correct horse")[0] == 200


def test_the_address_ceiling_locks_out_everyone_at_the_address_and_is_configurable(
    app, client_at, make_user, settings
):
    # The trade-off SECURITY.md states: at the ceiling, everyone sharing the address (an office
    # NAT, 127.0.0.1 while a fuzzer ran) is refused, the right password too.
    make_user("ann")
    make_user("admin")
    fuzzer, colleague = client_at(ATTACKER), client_at(ATTACKER)
    for k in range(settings.login_address_max_failures):
        assert login(fuzzer, f"user{k}", "guess")[0] == 401
    assert login(colleague, "admin", "correct horse")[0] == 429
    # Raised, the same failures leave the address open; 0 turns the ceiling off.
    for ceiling, address in (
        (settings.login_address_max_failures * 3, ("192.0.2.1", 1)),
        (0, ("192.0.2.2", 1)),
    ):
        app.state.settings = settings.model_copy(update={"login_address_max_failures": ceiling})
        fuzzer, colleague = client_at(address), client_at(address)
        for k in range(settings.login_address_max_failures * 2):
            assert login(fuzzer, f"user{k}", "guess")[0] == 401
        assert login(colleague, "admin", "correct horse")[0] == 200, ceiling


def test_the_address_ceiling_is_read_from_the_environment(monkeypatch):
    monkeypatch.setenv("BACKSEAT_LOGIN_ADDRESS_MAX_FAILURES", "0")
    assert Settings().login_address_max_failures == 0
    monkeypatch.setenv("BACKSEAT_LOGIN_ADDRESS_MAX_FAILURES", "-1")
    with pytest.raises(ValueError, match="login_address_max_failures"):
        Settings()


def test_unknown_usernames_get_the_same_answers_as_known_ones(client_at, make_user, settings):
    make_user("ann")
    known, unknown = client_at(ATTACKER), client_at(OWNER)
    answers = []
    for _ in range(settings.login_max_failures + 2):
        a, b = login(known, "ann", "guess"), login(unknown, "nobody", "guess")
        assert a[0] == b[0] and a[1]["error"]["code"] == b[1]["error"]["code"]  # type: ignore[index]
        # The same wait, give or take the second between the two requests.
        assert (a[2] is None) == (b[2] is None) and abs(int(a[2] or 0) - int(b[2] or 0)) <= 2
        answers.append(a[0])
    assert answers == [401] * settings.login_max_failures + [429, 429]


def test_unknown_and_login_less_usernames_cost_one_argon2_verification_like_known_ones(
    client_at, make_user, monkeypatch, db
):
    from backend.services.drives import annotator_user

    make_user("ann")
    annotator_user(db, "imported-labeler")  # an account with no usable password hash
    db.commit()
    verified: list[str] = []
    real = security._hasher

    class CountingHasher:  # a spy: the real argon2 runs
        def verify(self, hash_: str, password: str) -> bool:
            verified.append(hash_)
            return real.verify(hash_, password)

    monkeypatch.setattr(security, "_hasher", CountingHasher())
    c = client_at(ATTACKER)
    for username in ("ann", "nobody", "imported-labeler"):
        verified.clear()
        assert login(c, username, "guess")[0] == 401
        assert len(verified) == 1 and verified[0].startswith("$argon2"), username


def test_an_unknown_username_takes_as_long_as_a_known_one(client_at, make_user):
    # Without the dummy hash an unknown username answered ~50x faster; the bound is loose
    # so that a busy machine cannot fail it.
    make_user("ann")
    known, unknown = client_at(ATTACKER), client_at(OWNER)
    times: dict[str, list[float]] = {"ann": [], "nobody": []}
    for k in range(3):  # each a failure that checks the password (the third then locks)
        for name, c in (("ann", known), ("nobody", unknown))[:: 1 if k % 2 else -1]:
            start = time.perf_counter()
            assert login(c, name, "guess")[0] == 401
            times[name].append(time.perf_counter() - start)
    assert statistics.median(times["nobody"]) > 0.3 * statistics.median(times["ann"])


def test_ipv6_clients_are_counted_by_their_slash_64():
    assert client_address("2001:db8:1:2::1") == client_address("2001:db8:1:2:ffff::9") == "2001:db8:1:2::/64"
    assert client_address("2001:db8:1:3::1") != client_address("2001:db8:1:2::1")
    assert client_address("::ffff:203.0.113.9") == "203.0.113.9"
    assert client_address("203.0.113.9") == "203.0.113.9"


def test_concurrent_guesses_from_one_client_get_no_more_tries_than_sequential_ones(app, make_user, settings):
    from concurrent.futures import ThreadPoolExecutor

    make_user("ann")
    clients = [TestClient(app, base_url="https://testserver", client=ATTACKER) for _ in range(8)]
    try:
        with ThreadPoolExecutor(len(clients)) as pool:
            statuses = sorted(pool.map(lambda c: login(c, "ann", "guess")[0], clients))
    finally:
        for c in clients:
            c.close()
    # The attempts are counted one after another (PostgreSQL: the throttle rows are locked).
    assert statuses == [401] * settings.login_max_failures + [429] * (
        len(clients) - settings.login_max_failures
    )


def test_a_login_checking_its_password_holds_no_write_back(app, make_user, monkeypatch, tmp_path):
    # argon2 ran inside the login's writing transaction (and the process's SQLite writer
    # turn): every other write waited for the hash (~1 s on a busy machine). Here the hash
    # blocks until the test lets it go, and a label batch must be stored meanwhile.
    from concurrent.futures import ThreadPoolExecutor

    from tests.backend.drive_helpers import core_zip

    make_user("root", Role.admin)
    make_user("ann")
    batch = {"batch_id": "b0", "seq": 0, "samples": [{"frame": 0, "c_deg": 1.0, "client_t": 0.0}]}
    # One client, so every request goes through one event loop: one process's writer turn.
    with TestClient(app, base_url="https://testserver") as c, ThreadPoolExecutor(2) as pool:
        assert login(c, "root", "correct horse")[0] == 200
        c.headers["X-CSRF-Token"] = c.cookies["backseat_csrf"]
        pid = c.post("/api/projects", json={"name": "P"}).json()["id"]
        files = [("file", ("d.zip", core_zip(tmp_path, n=20)))]
        did = c.post(f"/api/projects/{pid}/drives", data={"format": "backseat"}, files=files).json()["id"]
        pass_id = c.post(f"/api/drives/{did}/passes", json={}).json()["id"]

        checking, let_go = threading.Event(), threading.Event()
        real = security._hasher

        class BlockingHasher:  # the real argon2, once the test lets it go
            def verify(self, hash_: str, password: str) -> bool:
                checking.set()
                assert let_go.wait(120), "the test never let the hash go"
                return real.verify(hash_, password)

        monkeypatch.setattr(security, "_hasher", BlockingHasher())
        other = {"username": "ann", "password": "correct horse"}
        logging_in = pool.submit(c.post, "/api/auth/login", json=other)
        assert checking.wait(60), "the login never checked its password"
        try:
            stored = pool.submit(c.post, f"/api/passes/{pass_id}/batches", json=batch)
            try:  # SQLite's busy timeout is 30 s: before, the batch waited it out
                r = stored.result(timeout=25)
            except TimeoutError:
                pytest.fail("the label batch waited for another login's password check")
            assert r.status_code == 200 and r.json()["accepted"] == 1, r.text
        finally:
            let_go.set()
        assert logging_in.result(timeout=60).status_code == 200


def test_a_right_password_takes_back_its_failure_from_the_address_count(client_at, make_user, settings):
    # The attempt is counted as failed while its password is checked; a right one takes that
    # back: right passwords, however many, never bring the address to its ceiling.
    make_user("ann")
    c = client_at(ATTACKER)
    for k in range(settings.login_address_max_failures - 1):
        assert login(c, f"user{k}", "guess")[0] == 401
    for _ in range(3):  # each is counted up to the ceiling while checked, then forgiven
        assert login(c, "ann", "correct horse")[0] == 200
    assert login(c, "nobody", "guess")[0] == 401  # the ceiling's failure
    assert login(c, "ann", "correct horse")[0] == 429
