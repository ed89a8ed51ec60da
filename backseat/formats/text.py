"""Text files of an upload (CSV logs, manifests, catalogs): UTF-8 (a byte-order mark is
dropped), no NUL bytes, CSV fields within csv's limit; anything else is a clear
:class:`ImportFailed` naming the file and line, never a decoding traceback."""

from __future__ import annotations

import csv
import io
from collections.abc import Iterator
from pathlib import Path

from backseat.formats.errors import ImportFailed, TooLarge

SNIFF_BYTES = 1 << 16
MAX_TEXT_BYTES = 512 * 1024**2
"""A log, manifest or catalog (an hour's driving_log.csv at 20 fps is ~10 MB)."""


def read_text(path: Path, *, file: str) -> str:
    """The file's text; refuses binary files (a NUL byte: checked in the first 64 KiB
    before the rest is read) and bytes that are not UTF-8."""
    if path.stat().st_size > MAX_TEXT_BYTES:
        raise TooLarge(
            f"larger than {MAX_TEXT_BYTES} bytes; a text file of a drive is far smaller", file=file
        )
    with open(path, "rb") as fh:
        head = fh.read(SNIFF_BYTES)
        if b"\0" in head:
            line = head[: head.index(b"\0")].count(b"\n") + 1
            raise ImportFailed("not a text file (it contains NUL bytes)", file=file, row=line)
        data = head + fh.read()
    if b"\0" in data:
        line = data[: data.index(b"\0")].count(b"\n") + 1
        raise ImportFailed("not a text file (it contains NUL bytes)", file=file, row=line)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = data[: e.start].count(b"\n") + 1
        raise ImportFailed(
            f"not UTF-8 text (byte 0x{data[e.start]:02x} at offset {e.start}); save it as UTF-8",
            file=file,
            row=line,
        ) from None


def read_lines(path: Path, *, file: str, max_line: int, what: str) -> Iterator[tuple[int, str]]:
    """(line number, text) of each line of a JSON-lines file, read one line at a time so a
    line is never held whole beyond ``max_line`` bytes: a longer one is a :class:`TooLarge`
    naming the line and the limit. The same checks as :func:`read_text` otherwise (size,
    NUL bytes, UTF-8, a byte-order mark dropped)."""
    if path.stat().st_size > MAX_TEXT_BYTES:
        raise TooLarge(
            f"larger than {MAX_TEXT_BYTES} bytes; a text file of a drive is far smaller", file=file
        )
    with open(path, "rb") as fh:
        lineno, offset = 0, 0
        while raw := fh.readline(max_line + 1):
            lineno += 1
            if len(raw) > max_line and not raw.endswith(b"\n"):
                raise TooLarge(
                    f"a line longer than {max_line} bytes (the limit for {what})", file=file, row=lineno
                )
            if b"\0" in raw:
                raise ImportFailed("not a text file (it contains NUL bytes)", file=file, row=lineno)
            try:
                text = raw.decode("utf-8-sig" if lineno == 1 else "utf-8")
            except UnicodeDecodeError as e:
                at = offset + e.start
                raise ImportFailed(
                    f"not UTF-8 text (byte 0x{raw[e.start]:02x} at offset {at}); save it as UTF-8",
                    file=file,
                    row=lineno,
                ) from None
            offset += len(raw)
            yield lineno, text.rstrip("\r\n")


def csv_rows(text: str, *, file: str) -> Iterator[tuple[int, list[str]]]:
    """(line number, cells) of each CSV record; a malformed record (a field longer than
    csv's limit, a bad quote) is an ImportFailed naming its line."""
    reader = csv.reader(io.StringIO(text, newline=""))
    while True:
        try:
            row = next(reader)
        except StopIteration:
            return
        except csv.Error as e:
            why = str(e)
            if "field larger than field limit" in why:
                why = f"a field is longer than {csv.field_size_limit()} characters"
            raise ImportFailed(f"not a valid CSV record: {why}", file=file, row=reader.line_num) from None
        yield reader.line_num, row


def csv_dicts(text: str, *, file: str) -> tuple[list[str], list[tuple[int, dict[str, str]]]]:
    """(header, [(line number, {column: cell})]) of a CSV with a header row."""
    rows = csv_rows(text, file=file)
    first = next(rows, None)
    if first is None:
        return [], []
    header = [h.strip() for h in first[1]]
    out = []
    for lineno, cells in rows:
        if not any(c.strip() for c in cells):
            continue
        out.append((lineno, dict(zip(header, cells, strict=False))))
    return header, out
