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
the same right as uploading a drive):

- server → browser, text: ``{"type": "hello", ...}`` once; ``{"type": "state", "state":
  ready|countdown|running|paused|ended|saving|saved, ...}`` on every change (``count``
  during the countdown, ``reason`` once ended, ``drive`` once saved); ``{"type": "error",
  "code", "message", "details"}`` (the socket closes after an error at connect, code
  4000 + HTTP status).
- server → browser, binary: one frame = 4-byte big-endian header length, the JSON header
  ``{"k", "t", "theta", "lateral", "heading_error", "wheels_off", "ack"}`` (``ack``: the seq of the last
  steer message the step used), then the JPEG.
- browser → server, text JSON: ``{"type": "steer", "value": [-1, 1], "seq": n}``;
  ``start``, ``pause``, ``resume``, ``restart``; ``{"type": "save", "kind", "name"}``.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import struct
from typing import Any
from urllib.parse import urlsplit

from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from pydantic import BaseModel, Field
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from backend.api.deps import SESSION_COOKIE, CurrentUser
from backend.api.routes.drives import public, storage_of
from backend.db import session_factory
from backend.errors import ApiError
from backend.models import Role, User
from backend.schemas.base import Id
from backend.services import access, users
from backend.services import sim_drives as service
from backend.services.sim_drives import COUNTDOWN_S, MAX_DRIVE_S, DriveSession
from backseat.sim.dynamics import VehicleParams
from backseat.sim.env import FPS
from backseat.sim.live import DRIVE_KINDS, TRACKS

router = APIRouter(tags=["drive_sim"])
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


def _int_param(ws: WebSocket, name: str, default: int) -> int:
    raw = ws.query_params.get(name)
    if raw is None or raw == "":
        return default
    try:
        return int(raw)
    except ValueError:
        raise service.validation_error(f"query.{name}", f"{raw!r} is not an integer") from None


def _open(ws: WebSocket, project_id: Id) -> tuple[int, str, DriveSession]:
    """Checks who may drive here and builds the session (track generation takes a while)."""
    with session_factory(ws.app.state.engine, write=False)() as db:
        user = _socket_user(ws, db)
        access.require_project(db, user, project_id, Role.admin)
        user_id, username = user.id, user.username
    track = ws.query_params.get("track") or "easy"
    seed = _int_param(ws, "seed", 0)
    service.check_track(track, seed)
    return user_id, username, DriveSession(track=track, seed=seed)


def _error(e: ApiError) -> dict[str, Any]:
    return {"type": "error", "code": e.code, "message": e.message, "details": e.details, "status": e.status}


@router.websocket("/projects/{project_id}/sim-drive")
async def drive_socket(ws: WebSocket, project_id: Id) -> None:
    await ws.accept()
    try:
        user_id, username, session = await run_in_threadpool(_open, ws, project_id)
    except ApiError as e:
        await ws.send_json(_error(e))
        await ws.close(code=4000 + e.status, reason=e.message[:120])
        return
    driver = _Driver(ws, session, project_id=project_id, user_id=user_id, username=username)
    try:
        await driver.run()
    finally:
        await driver.stop()
        session.close()


class _Driver:
    """One connection: reads the browser's messages and steps the session on the clock."""

    def __init__(self, ws: WebSocket, session: DriveSession, *, project_id: Id, user_id: Id, username: str):
        self.ws, self.session = ws, session
        self.project_id, self.user_id, self.username = project_id, user_id, username
        self.state = "ready"
        self.steer, self.seq = 0.0, 0
        self._clock: asyncio.Task[None] | None = None
        self._send_lock = asyncio.Lock()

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
        head = json.dumps(
            {
                "k": f.index,
                "t": f.t,
                "theta": f.theta,
                "lateral": f.lateral,
                "heading_error": f.heading_error,
                "wheels_off": f.wheels_off,
                "ack": self.seq,
            }
        ).encode()
        async with self._send_lock:
            await self.ws.send_bytes(struct.pack(">I", len(head)) + head + f.jpeg)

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
            self.session.step(self.steer)  # synchronous: a pause cannot cut a step in half
            await self._send_frame()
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
        self._clock = asyncio.create_task(self._drive_or_report())

    async def _stop_clock(self) -> None:
        if self._clock is not None:
            self._clock.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._clock
            self._clock = None

    # ---- the browser's messages ------------------------------------------------------------
    async def run(self) -> None:
        s = self.session
        await self._send_text(
            {
                "type": "hello",
                "track": s.track,
                "seed": s.seed,
                "fps": s.live.fps,
                "countdown_s": COUNTDOWN_S,
                "max_seconds": s.max_s,
            }
        )
        await self._send_frame()
        await self._set_state("ready")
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
                await self._send_text(_error(service.validation_error("message", "not a JSON object")))
                continue
            try:
                await self._handle(msg)
            except ApiError as e:
                await self._send_text(_error(e))

    async def _handle(self, msg: dict[str, Any]) -> None:
        kind = msg.get("type")
        if kind == "steer":
            value, seq = msg.get("value"), msg.get("seq")
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise service.validation_error("value", f"{value!r} is not a number in [-1, 1]")
            self.steer = max(-1.0, min(1.0, float(value)))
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
            await run_in_threadpool(self.session.restart)
            self.steer = 0.0
            await self._send_frame()
            self._start_clock()
        elif kind == "save" and self.state in ("paused", "ended"):
            await self._save(str(msg.get("kind", "")), str(msg.get("name", "")))
        elif kind in ("start", "pause", "resume", "restart", "save"):
            raise ApiError(409, "conflict", f"cannot {kind} while {self.state}")
        else:
            raise service.validation_error("type", f"{kind!r} is not a message this socket takes")

    async def _save(self, kind: str, name: str) -> None:
        before = self.state
        await self._set_state("saving")
        try:
            drive = await run_in_threadpool(self._save_sync, kind, name)
        except Exception as e:
            if not isinstance(e, ApiError):
                log.exception("saving a driven drive failed")
            err = e if isinstance(e, ApiError) else ApiError(500, "error", "the drive could not be saved")
            await self._send_text(_error(err))  # the error first, then the state it leaves
            await self._set_state(before, reason=self.session.live.reason)
            return
        await self._set_state("saved", drive=drive)

    def _save_sync(self, kind: str, name: str) -> dict[str, Any]:
        storage = storage_of(self.ws)  # type: ignore[arg-type]  # reads only .app
        with session_factory(self.ws.app.state.engine, write=True)() as db:
            user = db.get(User, self.user_id)
            if user is None or not user.is_active:
                raise ApiError(401, "unauthorized", "your account is no longer active")
            project = access.require_project(db, user, self.project_id, Role.admin)
            try:
                drive = self.session.save(
                    db, storage, project=project, kind=kind, name=name, recorded_by=self.username
                )
                db.commit()
            except BaseException:
                db.rollback()
                raise
            return public(drive).model_dump(mode="json")

    async def stop(self) -> None:
        await self._stop_clock()
