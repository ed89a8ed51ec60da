"""Tiny drives in every import format, for the backend tests."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import cv2
import numpy as np

from backseat.drive import Drive


def core_drive(n: int = 10, seed: int = 0) -> Drive:
    rng = np.random.default_rng(seed)
    return Drive(
        theta=np.linspace(-0.5, 0.5, n),
        t=np.arange(n) / 20.0,
        speed=np.full(n, 5.0),
        pose=np.zeros((n, 3)),
        frames=rng.integers(0, 256, (n, 24, 32, 3), dtype=np.uint8),
        meta={"name": f"tiny-{seed}"},
    )


def zip_dir(folder: Path) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for p in sorted(folder.rglob("*")):
            if p.is_file():
                zf.write(p, p.relative_to(folder).as_posix())
    return buf.getvalue()


def core_zip(tmp: Path, n: int = 10, seed: int = 0) -> bytes:
    d = core_drive(n, seed)
    d.save(tmp / f"core-{seed}")
    return zip_dir(tmp / f"core-{seed}")


def jpeg(seed: int = 0) -> bytes:
    img = np.random.default_rng(seed).integers(0, 256, (24, 32, 3), dtype=np.uint8)
    return cv2.imencode(".jpg", img)[1].tobytes()


def udacity_zip(
    n: int = 6, *, steering=None, corrupt_row: int | None = None, zero_row: int | None = None
) -> bytes:
    buf = io.BytesIO()
    steer = steering if steering is not None else np.linspace(-0.3, 0.3, n)
    with zipfile.ZipFile(buf, "w") as zf:
        lines = []
        for i in range(n):
            name = f"center_2016_12_01_13_30_{10 + i:02d}_287.jpg"
            lines.append(f"C:\\sim\\IMG\\{name}, left_{i}.jpg, right_{i}.jpg,{steer[i]},0.5,0,20.1")
            data = jpeg(i)
            if i == corrupt_row:
                data = b"\xff\xd8\xffnot really a jpeg"
            if i == zero_row:
                data = b""
            zf.writestr(f"IMG/{name}", data)
        zf.writestr("driving_log.csv", "\n".join(lines) + "\n")
    return buf.getvalue()


def donkey_zip(n: int = 6, deleted: tuple[int, ...] = (2,)) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        recs = []
        for i in range(n):
            zf.writestr(f"tub/images/{i}_cam_image_array_.jpg", jpeg(i))
            recs.append(
                json.dumps(
                    {
                        "_index": i,
                        "_timestamp_ms": 1000 + 50 * i,
                        "cam/image_array": f"{i}_cam_image_array_.jpg",
                        "user/angle": 0.1 * (i % 3),
                        "user/throttle": 0.3,
                    }
                )
            )
        zf.writestr("tub/catalog_0.catalog", "\n".join(recs) + "\n")
        manifest = [
            ["cam/image_array", "user/angle", "user/throttle"],
            ["image_array", "float", "float"],
            {},
            {},
            {
                "paths": ["catalog_0.catalog"],
                "current_index": n,
                "max_len": 1000,
                "deleted_indexes": list(deleted),
            },
        ]
        zf.writestr("tub/manifest.json", "\n".join(json.dumps(x) for x in manifest))
    return buf.getvalue()


def video_files(tmp: Path, n: int = 8, rows: int | None = None) -> tuple[bytes, bytes]:
    path = tmp / "drive.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 20.0, (32, 24))
    for i in range(n):
        w.write(np.full((24, 32, 3), i * 20, np.uint8))
    w.release()
    rows = n if rows is None else rows
    csv = "t,steering,speed\n" + "".join(f"{i / 20:.3f},{0.01 * i:.3f},3.0\n" for i in range(rows))
    return path.read_bytes(), csv.encode()


AUTHORS_ROW = (
    "C:\\x\\IMG\\center(theta=-4)_2018_03_21_19_00_{s:02d}_{ms:03d}.jpg,null,null,{theta},{c},1,0,11.4,"
    "{x},1.68,89.6,0.999,-0.016,0.038,0.0017"
)


def authors_csv(n: int = 8, c_scale: float = 3.0, bom: bool = False) -> bytes:
    lines = [
        AUTHORS_ROW.format(
            s=40 + i // 10,
            ms=100 * (i % 10),
            theta=-0.08 + 0.01 * i,
            c=c_scale * ((i % 5) - 2),
            x=179.6 + 0.5 * i,
        )
        for i in range(n)
    ]
    body = "\n".join(lines) + "\n"
    return (b"\xef\xbb\xbf" if bom else b"") + body.encode()
