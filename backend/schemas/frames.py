"""A drive's frames: telemetry, image chunks and thumbnails."""

from __future__ import annotations

from pydantic import BaseModel, Field


class ThumbnailsPublic(BaseModel):
    url: str
    every: int = Field(description="thumbnail k shows frame k * every")
    count: int
    width: int
    height: int


class FramePublic(BaseModel):
    index: int
    t: float
    theta: float
    speed: float
    x: float
    y: float
    yaw: float


class FramesPublic(BaseModel):
    drive_id: int
    start: int
    items: list[FramePublic]


class ChunkPublic(BaseModel):
    index: int
    start: int = Field(description="first frame index in the chunk")
    count: int
    bytes: int
    offsets: list[int] = Field(
        description="count + 1 byte offsets: frame start+i is bytes [offsets[i], offsets[i+1])"
    )
    etag: str
    url: str


class ChunkIndexPublic(BaseModel):
    drive_id: int
    n_frames: int
    fps: float
    chunk_frames: int
    chunks: list[ChunkPublic]
    thumbnails: ThumbnailsPublic
