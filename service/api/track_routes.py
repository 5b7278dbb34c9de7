"""``/v1/track``: a WebSocket that follows faces through the frames a client sends.

Each binary message is one encoded frame (JPEG, PNG, ... as ``/v1/detect`` takes); each gets
exactly one JSON answer (:class:`~service.api.schemas.TrackFrame`): its faces with track
ids, or ``skipped`` with a reason. The connection holds a
:class:`~service.eye.tracking.FaceTracker` (the belief carried from frame to frame) with its
own detector. Bounds per connection: a frame over ``max_body_bytes`` is answered
``too_large``; frames beyond ``track_max_fps`` (a token bucket holding one second's frames) are answered ``rate``; at most
``track_queue_frames`` frames wait while one is tracked -- a newer frame pushes the oldest
out, which is answered ``late`` (the server falls at most that many frames behind the
camera and never drops a frame silently); a
full search executor answers ``busy``; nothing received for ``track_idle_timeout_s`` closes
the connection (code 1000, reason ``idle``). The blocking work (decode, track) runs on the
worker's search threads, never on the event loop, one step at a time: a step answered
``timeout`` still runs on its thread, and the next frame waits in the queue until it ends
(the tracker is never stepped from two threads at once).

A frame answered ``skipped`` still passed in the video: before the next tracked frame the
tracker is told of every one (:meth:`~service.eye.tracking.FaceTracker.skip`: one more
prediction step each), and the most recent ``late`` ones (up to
:data:`MAX_SKIPPED_THUMBNAILS`) are decoded at 1/8 for the cut test, so that the tracker
compares consecutive frames and a frame tracked after skips is tracked, not taken for a
cut and searched whole.
"""

from __future__ import annotations

import asyncio
import dataclasses
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from ..engine.backend import Backend
from ..engine.decode import DecodeError, ImageLimits, decode_image
from ..eye.detectors import ImageError
from ..eye.tracker_options import FINER_SWEEPS, SERVICE_LOOK_EVERY, detector_options
from ..eye.tracking import STREAM_OPTIONS, FaceTracker
from .errors import ApiError
from .schemas import FaceOut, TrackedFaceOut, TrackFrame
from .upload import single_values

track_router = APIRouter(prefix="/v1")

POLICY_VIOLATION = 1008
"""WebSocket close code for a refused connection (bad key, unknown detector, bad options)."""
TRY_AGAIN_LATER = 1013
"""WebSocket close code while the worker is starting."""
MAX_LOOK_EVERY = 4
"""The largest ``look_every`` a client may ask for (every fourth frame lost 0.021 of the CNN
tracker's hit rate on the training clips, docs/tracking.md)."""
MAX_SKIPPED_THUMBNAILS = 8
"""Late frames kept (their bytes) for the cut test before the next tracked frame; older
ones only count as elapsed (their cut tests are lost)."""
THUMBNAIL_REDUCTION = 8
"""A skipped frame is decoded at this JPEG reduction: the cut test needs only a 128x72 thumbnail
(its histogram barely moves with the reduction, docs/tracking.md, "The cut test")."""


@dataclass(frozen=True)
class Skipped:
    """The frames skipped since the last tracked one: how many, and the bytes of the most
    recent late ones (oldest first)."""

    count: int = 0
    frames: tuple[bytes, ...] = ()

    @classmethod
    def of(cls, entries: list[tuple[int, bytes | None]]) -> "Skipped":
        """From a session's skipped entries (index, bytes of a late frame or ``None``)."""
        return cls(len(entries), tuple(d for _, d in entries if d is not None))


@dataclass(frozen=True)
class TrackLimits:
    """One connection's bounds (from :class:`~service.settings.Settings`)."""

    max_frame_bytes: int
    max_fps: float
    idle_timeout_s: float
    queue_frames: int = 1


def tell_skipped(tracker: FaceTracker, skipped: Skipped, limits: ImageLimits) -> None:
    """Tell the tracker of the frames skipped since its last step (oldest first): the ones
    without bytes only count, the late ones' thumbnails go through the cut test."""
    for _ in range(skipped.count - len(skipped.frames)):
        tracker.skip()
    for data in skipped.frames:
        try:
            tracker.skip(decode_image(data, limits, reduction=THUMBNAIL_REDUCTION).gray)
        except (DecodeError, ImageError):
            tracker.skip()


def track_frame(tracker: FaceTracker, backend: Backend, data: bytes, limits: ImageLimits, index: int,
                skipped: Skipped = Skipped()) -> TrackFrame:
    """Decode and track one frame (after the skipped ones): the blocking part, on a search
    thread. A JPEG is decoded at the coarsest reduction the tracker's next step can use
    (:meth:`~service.eye.tracking.FaceTracker.reduction`: 1/2 at 720p for a whole-frame
    search or a face over about 100 px, full resolution for a smaller followed face), unless
    the backend decodes everything in full (``decode_reduced=False``)."""
    t0 = time.perf_counter()
    tell_skipped(tracker, skipped, limits)
    try:
        image = decode_image(data, limits, reduction=tracker.reduction if backend.decode_reduced else 1)
        step = tracker.step(image.reduced)
    except DecodeError as exc:
        tracker.skip()
        return TrackFrame(index=index, skipped=True, reason=exc.code)
    except ImageError:
        tracker.skip()
        return TrackFrame(index=index, skipped=True, reason="invalid_image")
    faces = [TrackedFaceOut(**FaceOut.from_engine(tf.face).model_dump(), track_id=tf.track_id) for tf in step.faces]
    return TrackFrame(index=index, mode=step.mode, width=image.width, height=image.height,
                      ms=(time.perf_counter() - t0) * 1000.0, faces=faces)


def new_tracker(backend: Backend, max_faces: int, sweeps: str = "model", look_every: int | None = None,
                reacquire: str = "same_frame", scan_scale: float = 0.0) -> FaceTracker:
    """A tracker with its own detector (built on a search thread: a cascade loads a file);
    ``sweeps="model"``: :data:`~service.eye.tracking.STREAM_OPTIONS` (the sweeps at the
    model's resolution, no full scan of a new scene), ``"finer"``: the tracker's own
    defaults with the finer sweeps (:data:`~service.eye.tracker_options.FINER_SWEEPS`,
    ``track_sweeps``); ``look_every``: a followed face looked at on every n-th
    frame only (:meth:`~service.eye.tracking.TrackerOptions.looking_every`), ``None``: the
    detector's own (:func:`~service.eye.tracker_options.detector_options`) with its
    :data:`~service.eye.tracker_options.SERVICE_LOOK_EVERY`; ``reacquire``:
    ``"same_frame"`` or ``"next_frame"`` (``TrackerOptions.reacquire_at_once``, ``track_reacquire``);
    ``scan_scale`` > 0 with ``sweeps="model"``: a new scene scanned whole at that scale
    (``track_scan_scale``; only at that scale, by :data:`~service.eye.tracking.STREAM_OPTIONS`)."""
    if look_every is None:
        look_every = SERVICE_LOOK_EVERY.get(backend.name)
    options = detector_options(backend.name, look_every, max_faces=max_faces,
                               reacquire_at_once=reacquire == "same_frame")
    if sweeps == "finer":
        options = dataclasses.replace(options, **FINER_SWEEPS)
    elif sweeps == "model":
        options = dataclasses.replace(options, **STREAM_OPTIONS)
        if scan_scale > 0:
            options = dataclasses.replace(options, scan_new_scene=True, scan_scale=scan_scale)
    return FaceTracker(backend.model, backend.model.detector.build(), options)


class TrackSession:
    """One connection: a receiving loop and a tracking loop sharing a queue of waiting frames."""

    def __init__(self, ws: WebSocket, state: Any, backend: Backend, tracker: FaceTracker, limits: TrackLimits) -> None:
        self.ws, self.state, self.backend, self.tracker, self.limits = ws, state, backend, tracker, limits
        self.queue: deque[tuple[int, bytes]] = deque()
        """Frames waiting to be tracked, oldest first (at most ``limits.queue_frames``)."""
        self.skipped: list[tuple[int, bytes | None]] = []
        """Frames answered skipped and not yet told to the tracker, in order: their index and,
        for a late one, its bytes (for the tracker's cut test; ``None``: only counted)."""
        self.wake = asyncio.Event()
        self.idle = asyncio.Event()
        """Set while no step runs on a search thread (a timed-out step still runs)."""
        self.idle.set()
        self.done = False
        self._send_lock = asyncio.Lock()

    async def send(self, frame: TrackFrame) -> None:
        async with self._send_lock:
            await self.ws.send_text(frame.model_dump_json())

    async def receive(self) -> None:
        """Read frames until the client leaves or goes idle; answer the ones refused."""
        index = 0
        burst = max(1.0, self.limits.max_fps)  # a token bucket: up to one second's frames at once
        tokens, last = burst, time.monotonic()
        while True:
            try:
                msg = await asyncio.wait_for(self.ws.receive(), self.limits.idle_timeout_s)
            except asyncio.TimeoutError:
                await self.ws.close(1000, "idle")
                return
            if msg["type"] == "websocket.disconnect":
                return
            data = msg.get("bytes")
            i, index = index, index + 1
            now = time.monotonic()
            tokens, last = min(burst, tokens + (now - last) * self.limits.max_fps), now
            if data is None:
                await self.send(TrackFrame(index=i, skipped=True, reason="binary_frames_only"))
            elif len(data) > self.limits.max_frame_bytes:
                self.skip(i)
                await self.send(TrackFrame(index=i, skipped=True, reason="too_large"))
            elif tokens < 1.0:
                self.skip(i)
                await self.send(TrackFrame(index=i, skipped=True, reason="rate"))
            else:
                tokens -= 1.0
                if len(self.queue) >= self.limits.queue_frames:
                    j, old = self.queue.popleft()
                    self.skip(j, old)
                    await self.send(TrackFrame(index=j, skipped=True, reason="late"))
                self.queue.append((i, data))
                self.wake.set()

    def skip(self, index: int, data: bytes | None = None) -> None:
        """Remember a frame answered skipped (with its bytes if it is a late one), in index
        order; only the :data:`MAX_SKIPPED_THUMBNAILS` most recent keep their bytes."""
        self.skipped.append((index, data))
        self.skipped.sort(key=lambda s: s[0])
        with_bytes = [k for k, (_, d) in enumerate(self.skipped) if d is not None]
        for k in with_bytes[:-MAX_SKIPPED_THUMBNAILS]:
            self.skipped[k] = (self.skipped[k][0], None)

    def take(self) -> tuple[int, bytes, list[tuple[int, bytes | None]]] | None:
        """The oldest waiting frame and the entries of the frames skipped before it (then
        forgotten here)."""
        if not self.queue:
            return None
        i, data = self.queue.popleft()
        before = [s for s in self.skipped if s[0] < i]
        self.skipped = [s for s in self.skipped if s[0] > i]
        return i, data, before

    async def step(self, i: int, data: bytes, before: list[tuple[int, bytes | None]]) -> TrackFrame:
        """Track one frame on a search thread; ``idle`` is cleared until the thread is done
        with the tracker, which may be after the answer ``timeout`` was given."""
        loop = asyncio.get_running_loop()
        skipped = Skipped.of(before)

        def job() -> TrackFrame:
            try:
                return track_frame(self.tracker, self.backend, data, self.state.limits, i, skipped)
            finally:
                loop.call_soon_threadsafe(self.idle.set)

        self.idle.clear()
        try:
            return await self.state.runner.run(job)
        except ApiError as exc:
            if exc.code == "busy":  # never ran: the tracker was told of none of them
                self.idle.set()
                self.skipped = before + [(i, data)] + self.skipped
            return TrackFrame(index=i, skipped=True, reason=exc.code)

    async def track(self) -> None:
        """Track the waiting frames, oldest first, one at a time, until the session is done."""
        while True:
            if not self.queue and not self.done:
                await self.wake.wait()
            self.wake.clear()
            await self.idle.wait()
            taken = self.take()
            if taken is None:
                if self.done:
                    return
                continue
            frame = await self.step(*taken)
            try:
                await self.send(frame)
            except (WebSocketDisconnect, RuntimeError):
                return

    async def run(self) -> None:
        worker = asyncio.create_task(self.track())
        try:
            await self.receive()
        except WebSocketDisconnect:
            pass
        finally:
            self.done = True
            self.wake.set()
            try:
                await asyncio.wait_for(worker, self.state.runner.timeout_s)
            except asyncio.TimeoutError:
                worker.cancel()


TRACK_QUERY = ("detector", "max_faces", "look_every")
"""The query parameters of ``/v1/track``; any other, or one repeated with different values,
closes the handshake (nothing the client sent is ignored)."""


def _refused_query(pairs: list[tuple[str, str]]) -> str | None:
    """Why the handshake's query is refused (an unknown name, or the HTTP routes' rule for
    a name repeated with different values, :func:`~service.api.upload.single_values`), or ``None``."""
    unknown = [name for name, _ in pairs if name not in TRACK_QUERY]
    if unknown:
        return f"unknown query parameter {unknown[0]!r} (known: {', '.join(TRACK_QUERY)})"
    try:
        single_values(pairs, "query")
    except ApiError as exc:
        return exc.message
    return None


@track_router.websocket("/track")
async def track(websocket: WebSocket, detector: str | None = None, max_faces: int = 1,
                look_every: int | None = None) -> None:
    """Follow faces through binary frames; one JSON answer per frame (see the module docstring)."""
    app = websocket.app
    state = getattr(app.state, "service", None)
    if state is None or not app.state.ready:
        await websocket.close(TRY_AGAIN_LATER, "not ready")
        return
    keys = app.state.api_keys
    if keys and keys.match(websocket.headers.get("x-api-key")) is None:
        await websocket.close(POLICY_VIOLATION, "missing or wrong X-API-Key header")
        return
    refused = _refused_query(websocket.query_params.multi_items())
    if refused:
        await websocket.close(POLICY_VIOLATION, refused[:120])
        return
    try:
        backend = state.backends.get(detector or state.backends.default)
    except LookupError as exc:
        await websocket.close(POLICY_VIOLATION, str(exc)[:120])
        return
    if not 1 <= max_faces <= 16:
        await websocket.close(POLICY_VIOLATION, "max_faces must be 1-16")
        return
    if look_every is not None and not 1 <= look_every <= MAX_LOOK_EVERY:
        await websocket.close(POLICY_VIOLATION, f"look_every must be 1-{MAX_LOOK_EVERY}")
        return
    await websocket.accept()
    s = state.settings
    try:
        tracker = await state.runner.run(new_tracker, backend, max_faces, s.track_sweeps, look_every,
                                         s.track_reacquire, s.track_scan_scale)
    except (ApiError, ValueError) as exc:
        await websocket.close(POLICY_VIOLATION, str(exc)[:120])
        return
    limits = TrackLimits(s.max_body_bytes, s.track_max_fps, s.track_idle_timeout_s, s.track_queue_frames)
    await TrackSession(websocket, state, backend, tracker, limits).run()
