"""Kombu's filesystem transport (the embedded default broker), with messages written atomically.

Kombu's own ``_put`` creates the message file, then writes it; its ``_get`` moves any
``*.<queue>.msg`` file out of the queue folder and reads it at once, without taking the
writer's lock. On a loaded machine a reader can come between the two: it reads an empty
message, the JSONDecodeError stops the worker ("Unrecoverable error") and the task is lost
(kombu issue #1551; it happened in this project's CI). Here a message is written under a name
readers skip and renamed into place only when complete (a rename within a folder is atomic).
"""

from __future__ import annotations

import os
import uuid
from time import monotonic
from typing import Any

from kombu.exceptions import ChannelError
from kombu.transport import filesystem
from kombu.utils.encoding import str_to_bytes
from kombu.utils.json import dumps

# Celery's ``broker_transport`` for ``filesystem://`` URLs (see backend.queue): the API sends
# through it as the workers receive.
TRANSPORT = "backend.broker_fs:Transport"


class Channel(filesystem.Channel):
    def _put(self, queue: Any, payload: Any, **kwargs: Any) -> Any:  # type: ignore[override]  # as kombu.filesystem
        """Put ``payload`` onto ``queue``: written as ``.<id>.part``, then renamed to its
        ``<ms>_<id>.<queue>.msg`` name, which is all ``_get`` ever picks up."""
        ident = uuid.uuid4()
        folder = self.data_folder_out
        final = os.path.join(folder, f"{int(round(monotonic() * 1000))}_{ident}.{queue}.msg")
        partial = os.path.join(folder, f".{ident}.part")
        try:
            with open(partial, "wb") as f:
                f.write(str_to_bytes(dumps(payload)))
            os.replace(partial, final)
        except OSError as exc:
            raise ChannelError(f"Cannot add file {final!r} to directory") from exc


class Transport(filesystem.Transport):
    Channel = Channel
