"""Driving the built-in simulator from the browser (the Drive page) and saving the drive.

Where the simulator runs: on the server, which steps it at the simulator's control rate
(20 Hz) on its own clock and streams each camera frame as a JPEG over a WebSocket; the
browser only sends stick values. Why not in the browser: the simulator (track generation,
bicycle model, disturbances, the homography camera) exists once, in Python, and a recording
must be exactly what ``backseat/LaneFollow-v0`` would have done with the same steering, or
the synthetic backseat driver and evaluation disagree with what the person drove; a second,
JavaScript simulator would be a second definition of all of it. The cost is a network hop
per frame: on loopback ~2-3 ms against the 50 ms step (bench/browser_drive_latency.py).
Because the server's clock drives the simulation, a frame the browser shows late is still
recorded at its own step: the saved drive has every step, t = k / fps.

Protocol on ``/api/projects/{project_id}/sim-drive?track=easy&seed=3`` (project admins;
the same right as uploading a drive). With ``&model_id=N`` (and optionally ``&round=R``) it
is a drive-along (:mod:`backend.services.drive_along`): model N of the project steers and the
person takes the wheel with the stick or the takeover button; the model is loaded once when
the socket opens (an unknown model, another project's, one that cannot be loaded or one
trained on another camera's frames is an error naming ``query.model_id``), and its forward
for the frame shown runs on its own thread as soon as that frame has been sent, so a step
waits only for the clock and uses the input as it is then: a takeover is applied from the
first step after it arrives. With ``&task=ID`` as well it drives for that drive-along task of
a live round (:mod:`backend.services.drive_along_tasks`, whose docstring has the Drive page's
URL): the caller's own task, still open, with the query's model, track and seed; an annotator
may then drive, a recording ends when the task has its minutes, and a saved drive-along
counts toward the task in the transaction that saves it.

A drive-along's socket that drops is not the end of it (:mod:`backend.services.drive_parking`):
its clock stops, the stick is let go, and the session waits ``drive_resume_s`` (a setting)
for the person who opened it to reconnect with ``&session=TOKEN``; the new connection gets
the hello (``resumed`` true), the frame it stopped on and its state (paused), and goes on. When
the time runs out (or the server shuts down) it is saved as it stands. Anyone else's
``session=`` is a 4403, a second connection while one is open a 4409, an expired token a 4404.

- server → browser, text: ``{"type": "hello", ..., "model", "takeover"}`` once (``model``
  ``{"id", "name", "round"}`` and ``takeover`` the person's takeover settings in a
  drive-along, else null; ``session`` its token, ``resume_s``, ``resumed``); ``{"type": "state", "state":
  ready|countdown|running|paused|ended|saving|saved, ...}`` on every change (``count``
  during the countdown, ``reason`` once ended, ``drive`` once saved); ``{"type": "error",
  "code", "message", "details"}`` (the socket closes after an error at connect, code
  4000 + HTTP status).
- server → browser, binary: one frame = 4-byte big-endian header length, the JSON header
  ``{"k", "t", "theta", "lateral", "heading_error", "wheels_off", "ack"}`` (``ack``: the seq of the last
  steer message the step used), then the JPEG. A drive-along's header adds, for the step that
  made the frame (null on a frame no step made): ``who`` (``model`` | ``person``: the browser
  shows who has the wheel from this, never from its own stick), ``model_theta``,
  ``applied_theta``, ``correction_deg`` (the label that step stores) and ``model_ms`` (the
  model's forward for it).
- browser → server, text JSON: ``{"type": "steer", "value": [-1, 1], "seq": n, "button": bool}``
  (``button``: the takeover button is held; drive-along only, default false);
  ``start``, ``pause``, ``resume``, ``restart``; ``{"type": "save", "kind", "name"}`` (a
  drive-along needs no kind: it is saved as ``drive-along``, with the person's labels; one
  whose socket closes unsaved is saved as it stands, so a lost connection loses no driving).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import struct
from concurrent.futures import ThreadPoolExecutor
from typing import Any
from urllib.parse import urlsplit

import anyio
from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from pydantic import BaseModel, Field
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from backend.api.deps import SESSION_COOKIE, CurrentUser
from backend.api.routes.drives import public, storage_of
from backend.db import session_factory
from backend.domain_errors import DomainError
from backend.errors import ApiError, api_error, validation_error
from backend.models import DriveAlongTask, Role, User
from backend.schemas.base import Id
from backend.services import access, drive_along, drive_along_tasks, users
from backend.services import sim_drives as service
from backend.services.drive_parking import PARKING
from backend.services.sim_drives import COUNTDOWN_S, MAX_DRIVE_S, DriveSession
from backseat.sim.drive_along import StepRecord
from backseat.sim.dynamics import VehicleParams
from backseat.sim.env import FPS
from backseat.sim.live import DRIVE_KINDS, TRACKS

# a server shutting down saves the drive-alongs waiting for their driver to reconnect
router = APIRouter(tags=["drive_sim"], on_shutdown=[PARKING.expire_all])
log = logging.getLogger(__name__)

CATCH_UP_S = 0.25
"""When the server falls further behind its clock than this (a stalled machine), it restarts
the clock instead of stepping a burst; every step is still recorded."""


class DriveKind(BaseModel):
    id: str
    label: str


class DriveSimOptions(BaseModel):
    tracks: list[str]
    kinds: list[DriveKind] = Field(
        description="the paper's kinds of demonstration a recording is tagged with"
    )
    fps: float = Field(description="simulator steps (and frames) per second")
    countdown_s: int
    max_seconds: float = Field(description="a recording ends by itself after this long")
    theta_max_deg: float = Field(description="the simulated car's steering lock: steering 1.0")


@router.get("/sim-drive/options", response_model=DriveSimOptions)
def drive_options(user: CurrentUser) -> DriveSimOptions:
    """What the Drive page offers: tracks, the kinds a recording is tagged with, the rate."""
    return DriveSimOptions(
        tracks=list(TRACKS),
        kinds=[DriveKind(id=k, label=v) for k, v in DRIVE_KINDS.items()],
        fps=FPS,
        countdown_s=COUNTDOWN_S,
        max_seconds=MAX_DRIVE_S,
        theta_max_deg=VehicleParams().theta_max_deg,
    )


def _socket_user(ws: WebSocket, db: Session) -> User:
    """The caller, by API token or by the browser's session cookie (the one credential check,
    ``users.user_for_credentials``). A browser sends no CSRF header on a WebSocket, so the
    Origin must be this server instead (cross-site WebSocket hijacking)."""
    origin = ws.headers.get("origin")
    if origin is not None and urlsplit(origin).netloc != ws.headers.get("host", ""):
        raise ApiError(403, "forbidden", f"origin {origin} is not this server")
    auth = ws.headers.get("authorization", "")
    user, _ = users.user_for_credentials(
        db,
        bearer=auth[7:].strip() if auth.lower().startswith("bearer ") else None,
        session_cookie=ws.cookies.get(SESSION_COOKIE),
        csrf_header=None,
        settings=ws.app.state.settings,
    )
    return user


def _int_param(ws: WebSocket, name: str, default: int | None) -> int | None:
    raw = ws.query_params.get(name)
    if raw is None or raw == "":
        return default
    try:
        value = int(raw)
    except ValueError:
        raise validation_error(f"query.{name}", f"{raw!r} is not an integer") from None
    if not 0 <= value <= service.MAX_SEED:
        raise validation_error(f"query.{name}", f"{value} is not in [0, {service.MAX_SEED}]")
    return value


def _open(ws: WebSocket, project_id: Id) -> tuple[int, str, DriveSession, int | None]:
    """Checks who may drive here (and with which model) and builds the session: track
    generation and loading the model take a while. With ``task`` it drives for the caller's
    drive-along task of a live round (an annotator may: the task is theirs; its model, track
    and seed must be the query's, and a recording ends when the task has its minutes)."""
    track = ws.query_params.get("track") or "easy"
    with session_factory(ws.app.state.engine, write=False)() as db:
        user = _socket_user(ws, db)
        task_id = _int_param(ws, "task", None)
        project = access.require_project(
            db, user, project_id, Role.admin if task_id is None else Role.annotator
        )
        user_id, username = user.id, user.username
        seed = _int_param(ws, "seed", 0) or 0
        model_id, round_ = _int_param(ws, "model_id", None), _int_param(ws, "round", None)
        service.check_track(track, seed)
        if model_id is None:
            if task_id is not None:
                raise validation_error("query.model_id", "a drive-along task names its model")
            if round_ is not None:
                raise validation_error("query.round", "a round needs the model that drives (model_id)")
            return user_id, username, DriveSession(track=track, seed=seed), None
        max_s = MAX_DRIVE_S
        if task_id is not None:
            task = drive_along_tasks.check_task(db, user, task_id, model_id=model_id, track=track, seed=seed)
            max_s = min(MAX_DRIVE_S, drive_along_tasks.remaining_s(task))
        model, tag = drive_along.check_model(db, user, project, model_id, round_)
        camera = drive_along.trained_camera(db, model)
        settings = drive_along.takeover_settings(user)
        db.expunge(model)
    storage = storage_of(ws)  # type: ignore[arg-type]  # reads only .app
    cache = ws.app.state.settings.data_dir.resolve() / "cache"
    pilot = drive_along.load_pilot(storage, cache, model, tag, camera)
    session = drive_along.DriveAlongSession(
        track=track, seed=seed, pilot=pilot, person_id=user_id, settings=settings, max_s=max_s
    )
    return user_id, username, session, task_id


def _http(e: ApiError | DomainError, prefix: str = "") -> ApiError:
    """A service's domain error as the socket reports it: the connection's own fields are its
    query's (``query.track``), a message's are that message's keys (``kind``)."""
    return e if isinstance(e, ApiError) else api_error(e, prefix=prefix)


def _error(e: ApiError | DomainError) -> dict[str, Any]:
    e = _http(e)
    return {"type": "error", "code": e.code, "message": e.message, "details": e.details, "status": e.status}


def _resume(ws: WebSocket, project_id: Id, token: str) -> _Driver:
    """The parked drive-along ``token`` for the person who opened it (``&session=``): their
    rights are checked again (one made a viewer since cannot drive on), and so is the task it
    drives for; then it is theirs on this connection (drive_parking.Parking.claim)."""
    with session_factory(ws.app.state.engine, write=False)() as db:
        user = _socket_user(ws, db)
        driver = PARKING.peek(token, user_id=user.id, project_id=project_id)
        assert isinstance(driver, _Driver) and driver.along is not None
        access.require_project(db, user, project_id, Role.admin if driver.task_id is None else Role.annotator)
        if driver.task_id is not None:
            s = driver.along
            drive_along_tasks.check_task(
                db, user, driver.task_id, model_id=s.pilot.model_id, track=s.track, seed=s.seed
            )
    claimed = PARKING.claim(token, user_id=user.id, project_id=project_id)
    assert claimed is driver
    return driver


@router.websocket("/projects/{project_id}/sim-drive")
async def drive_socket(ws: WebSocket, project_id: Id) -> None:
    await ws.accept()
    token = ws.query_params.get("session") or None  # resuming a drive-along whose socket dropped
    try:
        if token is not None:
            driver = await run_in_threadpool(_resume, ws, project_id, token)
            driver.attach(ws)
        else:
            user_id, username, session, task_id = await run_in_threadpool(_open, ws, project_id)
            driver = _Driver(
                ws, session, project_id=project_id, user_id=user_id, username=username, task_id=task_id
            )
    except (ApiError, DomainError) as exc:
        e = _http(exc, "query.")
        await ws.send_json(_error(e))
        await ws.close(code=4000 + e.status, reason=e.message[:120])
        return
    try:
        await driver.run(resumed=token is not None)
    finally:
        # shielded: a connection's task can be cancelled as it closes (a server shutting down,
        # a test client), and what was driven must still be kept before the files go
        with anyio.CancelScope(shield=True):
            await driver.stop()
            # a drive-along waits for its driver to reconnect (then it is saved, as below)
            resume_s = float(ws.app.state.settings.drive_resume_s)
            if driver.token is None or not PARKING.park(driver.token, resume_s, driver.finish):
                await run_in_threadpool(driver.finish)


class _Driver:
    """One connection: reads the browser's messages and steps the session on the clock."""

    def __init__(
        self,
        ws: WebSocket,
        session: DriveSession,
        *,
        project_id: Id,
        user_id: Id,
        username: str,
        task_id: Id | None = None,
    ):
        self.ws, self.session = ws, session
        self.project_id, self.user_id, self.username = project_id, user_id, username
        self.task_id = task_id
        """The drive-along task it drives for: a saved drive-along counts toward it."""
        self.state = "ready"
        self.steer, self.seq, self.button = 0.0, 0, False
        self._clock: asyncio.Task[None] | None = None
        self._send_lock = asyncio.Lock()
        self.along = session if isinstance(session, drive_along.DriveAlongSession) else None
        self.token: str | None = None
        """A drive-along's session token: its driver resumes it with it when the socket drops."""
        if self.along is not None:
            self.token = PARKING.add(self, owner_id=user_id, project_id=project_id)
        self._saved: dict[str, Any] | None = None
        self._last_step: StepRecord | None = None
        self._last_ms: float | None = None
        # The model's forward for the frame shown now, started as soon as that frame is sent so
        # that a step waits only for the clock (on its own thread: torch off the event loop)
        self._forward: asyncio.Future[float] | None = None
        self._model_thread = ThreadPoolExecutor(1, thread_name_prefix="drive-along") if self.along else None

    def attach(self, ws: WebSocket) -> None:
        """A resumed session's new connection (its asyncio objects belong to this one's loop)."""
        self.ws, self._send_lock = ws, asyncio.Lock()
        self.seq = 0  # the new connection numbers its steer messages from 1 again

    # ---- sending ---------------------------------------------------------------------------
    async def _send_text(self, msg: dict[str, Any]) -> None:
        async with self._send_lock:
            await self.ws.send_text(json.dumps(msg))

    async def _set_state(self, state: str, **extra: Any) -> None:
        self.state = state
        s = self.session
        await self._send_text(
            {"type": "state", "state": state, "n_frames": s.n_frames, "t": s.n_frames / FPS, **extra}
        )

    async def _send_frame(self) -> None:
        f = self.session.frame
        head: dict[str, Any] = {
            "k": f.index,
            "t": f.t,
            "theta": f.theta,
            "lateral": f.lateral,
            "heading_error": f.heading_error,
            "wheels_off": f.wheels_off,
            "ack": self.seq,
        }
        rec = self._last_step
        if self.along is not None:  # who steered the step that made this frame, and with what
            head["who"] = rec.who if rec is not None else None
            head["model_theta"] = rec.model_theta if rec is not None else None
            head["applied_theta"] = rec.applied_theta if rec is not None else None
            head["correction_deg"] = rec.correction_deg if rec is not None else None
            head["model_ms"] = self._last_ms if rec is not None else None
        data = json.dumps(head).encode()
        async with self._send_lock:
            await self.ws.send_bytes(struct.pack(">I", len(data)) + data + f.jpeg)

    # ---- the clock -------------------------------------------------------------------------
    async def _drive(self) -> None:
        """Count down, then step at the simulator's rate until the attempt ends."""
        for n in range(COUNTDOWN_S, 0, -1):
            await self._set_state("countdown", count=n)
            await asyncio.sleep(1.0)
        await self._set_state("running")
        loop = asyncio.get_running_loop()
        dt = 1.0 / self.session.live.fps
        base, k = loop.time(), 0
        while True:
            k += 1
            late = loop.time() - (base + k * dt)
            if late < 0:
                await asyncio.sleep(-late)
            elif late > CATCH_UP_S:
                base = loop.time() - k * dt
            if self.along is None:
                self.session.step(self.steer)  # synchronous: a pause cannot cut a step in half
            else:
                model_steer = await self._model_steer()
                # the person's input as it is now: a takeover counts from this very step
                self._last_step, _ = self.along.step_along(model_steer, self.steer, self.button)
                self._last_ms = self.along.model_ms[-1]
            await self._send_frame()
            self._start_forward()  # after the frame went out: that send is what the person waits for
            if self.session.ended:
                await self._set_state("ended", reason=self.session.live.reason)
                return

    async def _drive_or_report(self) -> None:
        try:
            await self._drive()
        except (WebSocketDisconnect, RuntimeError, OSError):
            pass  # the browser went away mid-send; the reader ends the connection
        except Exception:
            log.exception("drive clock failed")
            with contextlib.suppress(Exception):
                await self._send_text(
                    _error(ApiError(500, "error", "the simulator failed; restart the drive"))
                )

    def _start_clock(self) -> None:
        self._start_forward()
        self._clock = asyncio.create_task(self._drive_or_report())

    def _start_forward(self) -> None:
        """The model's steering for the frame now shown, computed off the event loop."""
        if self.along is None or self.session.ended or self._forward is not None:
            return
        loop = asyncio.get_running_loop()
        self._forward = loop.run_in_executor(self._model_thread, self.along.model_steer)

    async def _model_steer(self) -> float:
        self._start_forward()
        assert self._forward is not None
        try:
            # shielded: a pause cancels the clock, not the forward (a thread cannot stop halfway)
            return await asyncio.shield(self._forward)
        finally:
            if self._forward.done():
                self._forward = None

    async def _stop_clock(self) -> None:
        if self._clock is not None:
            self._clock.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._clock
            self._clock = None

    # ---- the browser's messages ------------------------------------------------------------
    async def run(self, *, resumed: bool = False) -> None:
        s = self.session
        await self._send_text(
            {
                "type": "hello",
                "track": s.track,
                "seed": s.seed,
                "fps": s.live.fps,
                "countdown_s": COUNTDOWN_S,
                "max_seconds": s.max_s,
                **self._pilot_hello(),
                "session": self.token,
                "resume_s": float(self.ws.app.state.settings.drive_resume_s) if self.token else None,
                "resumed": resumed,
            }
        )
        await self._send_frame()  # resumed: the frame it stopped on
        extra: dict[str, Any] = {}
        if self.state == "ended":
            extra["reason"] = s.live.reason
        if self.state == "saved":
            extra["drive"] = self._saved
        await self._set_state(self.state, **extra)
        while True:
            try:
                text = await self.ws.receive_text()
            except WebSocketDisconnect:
                return
            try:
                msg = json.loads(text)
                if not isinstance(msg, dict):
                    raise ValueError
            except ValueError:
                await self._send_text(_error(validation_error("message", "not a JSON object")))
                continue
            try:
                await self._handle(msg)
            except (ApiError, DomainError) as e:
                await self._send_text(_error(e))

    def _pilot_hello(self) -> dict[str, Any]:
        """The hello's model and takeover rule (None for a person's own drive)."""
        if self.along is None:
            return {"model": None, "takeover": None}
        pilot = self.along.pilot
        # the tag's model_id is the same model; its round says which round the drive joins
        model = {"id": pilot.model_id, "name": pilot.name, "round": (pilot.tag or {}).get("round")}
        return {"model": model, "takeover": self.along.settings.to_dict()}

    async def _handle(self, msg: dict[str, Any]) -> None:
        kind = msg.get("type")
        if kind == "steer":
            value, seq = msg.get("value"), msg.get("seq")
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise validation_error("value", f"{value!r} is not a number in [-1, 1]")
            button = msg.get("button", False)
            if not isinstance(button, bool):
                raise validation_error("button", f"{button!r} is not true or false")
            self.steer, self.button = max(-1.0, min(1.0, float(value))), button
            if isinstance(seq, int) and not isinstance(seq, bool):
                self.seq = seq
        elif kind == "start" and self.state == "ready":
            self._start_clock()
        elif kind == "pause" and self.state in ("countdown", "running"):
            await self._stop_clock()
            await self._set_state("paused")
        elif kind == "resume" and self.state == "paused":
            self._start_clock()
        elif kind == "restart" and self.state not in ("saving",):
            await self._stop_clock()
            await self._settle_forward()
            await run_in_threadpool(self.session.restart)
            self.steer, self.button, self._last_step = 0.0, False, None
            await self._send_frame()
            self._start_clock()
        elif kind == "save" and self.state in ("paused", "ended"):
            await self._save(str(msg.get("kind", "")), str(msg.get("name", "")))
        elif kind in ("start", "pause", "resume", "restart", "save"):
            raise ApiError(409, "conflict", f"cannot {kind} while {self.state}")
        else:
            raise validation_error("type", f"{kind!r} is not a message this socket takes")

    async def _save(self, kind: str, name: str) -> None:
        before = self.state
        await self._set_state("saving")
        try:
            drive = await run_in_threadpool(self._save_sync, kind, name)
        except Exception as e:
            if not isinstance(e, ApiError | DomainError):
                log.exception("saving a driven drive failed")
            err = (
                e
                if isinstance(e, ApiError | DomainError)
                else ApiError(500, "error", "the drive could not be saved")
            )
            await self._send_text(_error(err))  # the error first, then the state it leaves
            await self._set_state(before, reason=self.session.live.reason)
            return
        self._saved = drive
        await self._set_state("saved", drive=drive)

    def _save_sync(self, kind: str, name: str) -> dict[str, Any]:
        storage = storage_of(self.ws)  # type: ignore[arg-type]  # reads only .app
        with session_factory(self.ws.app.state.engine, write=True)() as db:
            user = db.get(User, self.user_id)
            if user is None or not user.is_active:
                raise ApiError(401, "unauthorized", "your account is no longer active")
            minimum = Role.admin if self.task_id is None else Role.annotator
            project = access.require_project(db, user, self.project_id, minimum)
            try:
                drive = self.session.save(
                    db, storage, project=project, kind=kind, name=name, recorded_by=self.username
                )
                task = db.get(DriveAlongTask, self.task_id) if self.task_id is not None else None
                if task is not None:  # in the same transaction: the drive counts toward its task
                    drive_along_tasks.complete_task(db, task, drive)
                db.commit()
            except BaseException:
                db.rollback()
                raise
            return public(drive).model_dump(mode="json")

    def finish(self) -> None:
        """The connection is over: a drive-along it closed on before it was saved is saved as
        it stands (the person's labels with it), so what was driven is kept, not lost with the
        connection; then the session's files go."""
        s = self.along
        try:
            if s is not None and s.saved_drive_id is None and s.n_frames >= service.MIN_FRAMES:
                self._save_sync("", f"{s.default_name('')} (kept when the connection closed)")
        except Exception:
            log.exception("keeping a drive-along whose connection closed failed")
        finally:
            if self._model_thread is not None:
                self._model_thread.shutdown(wait=True)
            self.session.close()

    async def _settle_forward(self) -> None:
        """Waits out a forward in flight (it reads the attempt's frame) and drops its answer."""
        if self._forward is not None:
            with contextlib.suppress(Exception):
                await self._forward
            self._forward = None

    async def stop(self) -> None:
        """The connection is over: the clock stops where it is (a drive-along may be resumed
        from there), and the person's hand is no longer on the stick."""
        await self._stop_clock()
        await self._settle_forward()
        if self.state in ("countdown", "running"):
            self.state = "ended" if self.session.ended else "paused"
        self.steer, self.button = 0.0, False
