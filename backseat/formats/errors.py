"""What a format reader raises. Nothing here knows HTTP or form fields: the server maps
each class to its 4xx answer, the CLI to a message naming its own options."""

from __future__ import annotations


class ImportFailed(ValueError):
    """A drive cannot be imported from what was given. ``file``/``row``/``field`` locate
    the problem (the file as named inside the upload, its line, the column or key)."""

    def __init__(self, message: str, *, file: str = "", row: int | None = None, field: str = "") -> None:
        self.file, self.row, self.field = file, row, field
        self.reason = message
        where = ", ".join(
            p
            for p in (file, f"row {row}" if row is not None else "", f"field {field!r}" if field else "")
            if p
        )
        self.location = ":".join(str(p) for p in (file, row, field) if p not in ("", None))
        super().__init__(f"{where}: {message}" if where else message)


class UnsafeUpload(ImportFailed):
    """The upload itself cannot be opened safely: not an archive, links or devices inside
    it, members that leave it, a file that is not what its format needs (a folder)."""


class TooLarge(ImportFailed):
    """The upload unpacks to more members or bytes than a drive may have."""


class OptionRefused(ImportFailed):
    """Import options the format cannot honour; ``refused`` is [(option name, why)]."""

    def __init__(self, refused: list[tuple[str, str]]) -> None:
        self.refused = refused
        super().__init__("; ".join(f"{name}: {why}" for name, why in refused))
        self.location = refused[0][0]
