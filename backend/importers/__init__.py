"""Drive imports on the server: unpack an upload (:mod:`.archive`), validate its options
with the one model REST and the CLI share (:mod:`.options`), and read it with a format of
the core's registry (:mod:`backseat.formats`: one module per format, each declaring its
name, file patterns, refused options and reader). Nothing here touches the database or
storage; :mod:`backend.services.drives` moves a finished import into place atomically,
and maps the core's errors to the API's 4xx answers."""

from __future__ import annotations

from backend.importers.archive import (
    MAX_ARCHIVE_MEMBERS,
    MAX_UNCOMPRESSED_BYTES,
    ArchiveSource,
    is_archive,
    open_archive,
    safe_extract,
)
from backseat.formats import (
    FORMATS,
    Imported,
    ImportFailed,
    ImportOptions,
    OptionRefused,
    Source,
    Ticker,
    TooLarge,
    UnsafeUpload,
    check_options,
    read_drive,
)
from backseat.formats.authors import labels_for as authors_labels_for

import_source = read_drive
"""The core's reader under the name older callers use."""

__all__ = [
    "FORMATS",
    "ArchiveSource",
    "open_archive",
    "MAX_ARCHIVE_MEMBERS",
    "MAX_UNCOMPRESSED_BYTES",
    "ImportFailed",
    "ImportOptions",
    "Imported",
    "OptionRefused",
    "Source",
    "Ticker",
    "TooLarge",
    "UnsafeUpload",
    "authors_labels_for",
    "check_options",
    "import_source",
    "is_archive",
    "read_drive",
    "safe_extract",
]
