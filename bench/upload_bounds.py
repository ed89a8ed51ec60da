"""What refusing a hostile archive costs (issue #23 item 18): the time and the peak
memory growth (tracemalloc's peak, which also slows each run) of
:func:`backend.importers.open_archive` (plus the donkey reader where it reads) on

- a tar and a zip of 500,001 one-byte members (refused on their count, before listing),
  beside what listing the tar whole costs (``tarfile.getmembers``, the old first step);
- a 20-frame Donkeycar tub beside 100,000 one-byte junk members (refused as mostly unused,
  and the bytes written to the scratch folder while finding out).

    .venv/bin/python bench/upload_bounds.py

Figures go to bench/results/upload_bounds.txt, with the machine and its load.
"""

from __future__ import annotations

import io
import os
import sys
import tarfile
import tempfile
import time
import tracemalloc
import zipfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from backend.importers import ImportFailed, ImportOptions, open_archive, read_drive  # noqa: E402
from bench.machine import cpu_text, machine  # noqa: E402
from tests.backend.drive_helpers import donkey_zip  # noqa: E402

OUT = Path(__file__).resolve().parent / "results" / "upload_bounds.txt"


def tar_of(path: Path, files: dict[str, bytes], n_junk: int) -> None:
    with tarfile.open(path, "w") as tf:
        for name, data in files.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tf.addfile(info, io.BytesIO(data))
        info = tarfile.TarInfo("")
        for i in range(n_junk):
            info.name = f"tub/junk/{i}.bin"
            info.size = 1
            tf.addfile(info, io.BytesIO(b"x"))


def zip_of(path: Path, n: int) -> None:
    with zipfile.ZipFile(path, "w") as zf:
        for i in range(n):
            zf.writestr(f"junk/{i}.bin", b"x")


def measure(label: str, fn) -> str:
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        outcome = f"accepted: {fn()}"
    except ImportFailed as e:
        outcome = f"refused: {e}"
    dt = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1] / 1024**2
    tracemalloc.stop()
    return f"{label}: {dt:.2f} s, peak Python heap +{peak:.1f} MB; {outcome[:200]}"


def main() -> None:
    lines = [f"# upload bounds, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"]
    info = machine()
    lines.append(f"machine: {cpu_text(info)}; load average {os.getloadavg()[0]:.1f}")
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        tar_of(t / "many.tar", {}, 500_001)
        zip_of(t / "many.zip", 500_001)
        lines.append(
            measure("500,001-member tar, open_archive", lambda: open_archive(t / "many.tar", t / "a"))
        )
        lines.append(
            measure("500,001-member zip, open_archive", lambda: open_archive(t / "many.zip", t / "b"))
        )
        with zipfile.ZipFile(io.BytesIO(donkey_zip(20, deleted=()))) as zf:
            tub = {i.filename: zf.read(i) for i in zf.infolist()}
        tar_of(t / "junk.tar", tub, 100_000)

        def junk() -> str:
            src = open_archive(t / "junk.tar", t / "c")
            try:
                read_drive(src, t / "drive", ImportOptions(format="donkey"))
            finally:
                written = sum(p.stat().st_size for p in (t / "c").rglob("*") if p.is_file())
                lines.append(
                    f"  (scratch folder after the 100,000-junk tar: {written} bytes in "
                    f"{sum(1 for p in (t / 'c').rglob('*') if p.is_file())} files)"
                )
            return "drive read"

        lines.append(measure("20-frame tub + 100,000 junk members (tar), open_archive + read", junk))
        # last, as its memory stays: the old first step, listing every member
        lines.append(
            measure(
                "500,001-member tar, tarfile.getmembers (the old first step)",
                lambda: len(tarfile.open(t / "many.tar").getmembers()),  # noqa: SIM115
            )
        )
    text = "\n".join(lines) + "\n"
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
