"""Writes ``donkey_burst_tub/`` with Donkeycar's own ``Tub`` class (donkeycar 5.3.0,
``donkeycar/parts/tub_v2.py`` and ``datastore_v2.py``), the fixture of
tests/backend/test_import_donkey_burst.py. Not run by the tests: the project does not
depend on donkeycar (its install pulls pandas, tornado, paho-mqtt, pyserial, ...), so the
tub it wrote is committed. To regenerate, in a throwaway virtualenv::

    pip install numpy pillow && pip install --no-deps donkeycar==5.3.0
    python tests/backend/data/make_donkey_burst_tub.py tests/backend/data/donkey_burst_tub

The two modules are loaded from the installed package without running
``donkeycar/__init__.py`` (which needs pyfiglet and imports the whole vehicle stack).

The tub: 12 records at Donkeycar's default loop rate (DRIVE_LOOP_HZ = 20, so ~50 ms
apart), then 12 written back to back as a fast loop writes them (most share a
millisecond), then 12 more at 20 Hz; max_catalog_len=16 so it spans three catalogs; and
record 5 deleted with ``Tub.delete_records``, as the Donkeycar UI does.
"""

from __future__ import annotations

import importlib.util
import shutil
import sys
import time
import types
from pathlib import Path


def load_tub_class():
    spec = importlib.util.find_spec("donkeycar")
    assert spec is not None and spec.submodule_search_locations, "pip install --no-deps donkeycar"
    base = Path(list(spec.submodule_search_locations)[0])
    for name in ("donkeycar", "donkeycar.parts"):
        sys.modules[name] = types.ModuleType(name)
    for mod in ("datastore_v2", "tub_v2"):
        s = importlib.util.spec_from_file_location(f"donkeycar.parts.{mod}", base / "parts" / f"{mod}.py")
        m = importlib.util.module_from_spec(s)
        sys.modules[s.name] = m
        s.loader.exec_module(m)
    return sys.modules["donkeycar.parts.tub_v2"].Tub


def main(out: Path) -> None:
    import numpy as np

    Tub = load_tub_class()
    if out.exists():
        shutil.rmtree(out)
    tub = Tub(
        str(out),
        inputs=["cam/image_array", "user/angle", "user/throttle", "user/mode"],
        types=["image_array", "float", "float", "str"],
        metadata=[],
        max_catalog_len=16,
    )
    rng = np.random.default_rng(0)
    k = 0

    def record() -> None:
        nonlocal k
        img = rng.integers(0, 256, (12, 16, 3), dtype=np.uint8)
        tub.write_record(
            {
                "cam/image_array": img,
                "user/angle": float(np.sin(k / 5.0)) * 0.8,
                "user/throttle": 0.3,
                "user/mode": "user",
            }
        )
        k += 1

    for phase in ("loop", "burst", "loop"):
        for _ in range(12):
            t0 = time.time()
            record()
            if phase == "loop":
                time.sleep(max(0.0, 0.05 - (time.time() - t0)))
    tub.delete_records(5)
    tub.close()


if __name__ == "__main__":
    main(Path(sys.argv[1]))
