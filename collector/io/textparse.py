"""Parsing of ``<timestamp> v1 v2 ...`` text streams with pyarrow.

Two paths produce the same result:

* the fast path hands the text to pyarrow's multi-threaded CSV reader with a fixed column
  count, a file longer than :data:`PARSE_BLOCK_BYTES` one block of lines at a time; rows of
  another width are dropped by a byte-level filter first, or reach a small callback that counts
  and skips them (real pose files interleave thousands of such junk rows);
* the robust path, taken only when the fast one cannot express the file (a value that is not a
  number, mixed accepted widths, fractional timestamps, odd whitespace, comments between rows),
  splits every line into tokens with Arrow compute kernels and validates them with regular
  expressions. It is several times slower but still free of per-row Python.
"""

from __future__ import annotations

import codecs
import os
import re
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import BinaryIO

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pacsv

from collector.core.errors import IngestError
from collector.core.timing import NS_PER_S

#: Bound on the peak memory of a parse, as a multiple of the file's size (the text, its lines
#: and tokens, the columns); a file needing more than the machine has is refused up front.
PARSE_MEMORY_FACTOR = 4
#: Text parsed at a time in a file longer than this (cut at a line end): the parse's memory
#: beyond its result is a few times this, whatever the file's length.
PARSE_BLOCK_BYTES = 16 << 20
#: Where this many bytes in a row hold at least half binary bytes (below TAB, DEL, or above
#: ASCII and no UTF-8 text), a stream's text has ended: a file preallocated and never written
#: (NUL bytes), erased flash (0xFF), another file's bytes. The rows before are kept and the
#: rest is not read. A stray byte or two inside a row leave it an unparseable row instead.
BINARY_RUN_BYTES = 64
#: Bytes read at a time while looking for the end of a file's text.
_READ_BYTES = 1 << 20
#: Bytes looked at a time for binary ones, past a first look at the extremes.
_SCAN_BYTES = 1 << 16
#: Bytes within which a line of text in an encoding other than UTF-8 ends (a comment line in
#: Latin-1, CP1251, GBK): bytes above ASCII without a newline for longer are binary ones.
_LINE_BYTES = 1 << 12
_SNIFF_LINES = 200
_UTF8_BOM = b"\xef\xbb\xbf"
#: Byte-order marks of UTF-16 and UTF-32 text (little and big endian), which no recorder writes
#: but an editor or a shell redirection on Windows may.
_UTF16_BOMS = (b"\xff\xfe", b"\xfe\xff")
_UTF32_BOMS = (b"\xff\xfe\x00\x00", b"\x00\x00\xfe\xff")
#: The first bytes of a file looked at for its encoding and line endings.
_HEAD_BYTES = 1 << 16
_NUMBER_RE = r"^[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?$|^[+-]?(?:nan|inf|infinity)$"
_INTEGER_RE = r"^[+-]?\d+$"
#: A number with a decimal comma, among whitespace-separated tokens.
_DECIMAL_COMMA_RE = re.compile(r"[+-]?\d+,\d+")
_DECIMAL_RE = r"^[+-]?\d+(?:\.\d*)?$"
#: An integer part that surely fits int64: up to 18 digits, or 19 below 9e18 (epoch
#: nanoseconds, 1.7e18 today, have 19 digits).
_INT64_WHOLE_RE = r"^[+-]?(?:\d{1,18}|[1-8]\d{18})(?:\.|$)"


@dataclass
class ParsedText:
    """What a stream file holds, before any timing logic.

    ``t_int`` and ``t_frac_e9`` together are the raw timestamps exactly: the integer part and the
    fractional part scaled by 1e9 (``None`` for the integer stamps every known recorder writes).
    """

    t_int: np.ndarray
    t_frac_e9: np.ndarray | None
    values: np.ndarray
    dropped: Counter[str] = field(default_factory=Counter)
    comment_lines: int = 0
    #: Offset of the binary bytes that ended the text (see :data:`BINARY_RUN_BYTES`), and the
    #: bytes from there to the end of the file, which were not read.
    binary_at: int | None = None
    binary_bytes: int = 0

    @property
    def rows(self) -> int:
        return len(self.t_int)

    def t_float(self, rows: int | None = None) -> np.ndarray:
        """The stamps as floats (of the first ``rows`` only, when given)."""
        t = self.t_int[:rows].astype(np.float64)
        return t if self.t_frac_e9 is None else t + self.t_frac_e9[:rows] / NS_PER_S


class _Fallback(Exception):
    """The fast path met something only the robust path handles."""


class _DecimalComma(Exception):
    """The rows write their numbers with a decimal comma (``0,105991``): a comma would be read
    as a delimiter, every row then of the wrong width or with its values cut in two."""

    def __init__(self, line: str) -> None:
        super().__init__(line)
        self.line = line


def parse_stream_text(
    path: Path,
    value_counts: tuple[int, ...],
    n_keep: int,
    rows: RowFilter | None = None,
    *,
    block_bytes: int = PARSE_BLOCK_BYTES,
) -> ParsedText:
    """Parse ``path``, keeping rows with ``value_counts`` values after the timestamp.

    Only the first ``n_keep`` values of each kept row are returned. Comment (``#``) and blank lines
    are skipped; rows of another width are counted as ``wrong_column_count``; a last line cut off
    mid-write as ``truncated_line``; rows whose tokens are not numbers as ``unparseable``.
    ``rows``, a row-local filter, is applied to each block's rows before they join the result.

    A file longer than ``block_bytes`` is parsed in blocks of lines of about that size, so that
    only one block's text, table and temporaries exist besides the growing result; a file the
    fast path cannot express (see the module's docstring) is parsed whole, as a short one is.
    """
    try:
        with _open_input(path) as fh:
            size = os.fstat(fh.fileno()).st_size
            blocked = None
            if size > block_bytes:
                try:
                    blocked = _parse_blocks(fh, size, value_counts, n_keep, rows, block_bytes)
                except OSError as exc:
                    raise _unreadable(path, exc) from None
            if blocked is None:
                data, binary_at = _read_text(path, fh)
            else:
                binary_at = blocked.binary_at
            if binary_at is not None:
                _refuse_text_after(path, fh, size, binary_at)
        if blocked is not None:
            parsed = blocked
        else:
            truncated = 0
            if binary_at is not None:  # the text ends at its last newline before the binary
                end = data.rfind(b"\n") + 1
                truncated = int(bool(data[end:].strip()))
                del data[end:]
            parsed = _parse_whole(data, value_counts, n_keep)
            parsed.dropped["truncated_line"] += truncated
            parsed.dropped = +parsed.dropped
            if rows is not None:
                parsed = _filtered(parsed, rows)
        if binary_at is not None:
            parsed.binary_at, parsed.binary_bytes = binary_at, size - binary_at
    except _DecimalComma as exc:
        raise IngestError(
            f"numbers are written with a decimal comma ({exc.line[:60]!r})",
            path=path,
            expected="a decimal point, as in '0.105991'",
            hint="the app formatted them in the phone's language; convert the file "
            "(sed 's/,/./g') or record with the phone set to English",
        ) from None
    return parsed


#: A row-local filter: (integer stamps, fractions or None, values) -> the rows kept, in order,
#: and the number of rows dropped for each reason.
RowFilter = Callable[
    [np.ndarray, "np.ndarray | None", np.ndarray],
    tuple[np.ndarray, "np.ndarray | None", np.ndarray, Counter[str]],
]


def _filtered(parsed: ParsedText, rows: RowFilter) -> ParsedText:
    t_int, t_frac, values, dropped = rows(parsed.t_int, parsed.t_frac_e9, parsed.values)
    parsed.dropped.update(dropped)
    return replace(parsed, t_int=t_int, t_frac_e9=t_frac, values=values)


def _parse_whole(data: bytes | bytearray, value_counts: tuple[int, ...], n_keep: int) -> ParsedText:
    dropped: Counter[str] = Counter()
    end = _complete_end(data)
    if end < len(data):
        dropped["truncated_line"] += 1
    start, comments, sample = _first_data_line(data, end)
    if start >= end:
        return _empty(n_keep, dropped, comments)
    delimiter, width, filter_width = _sniff(sample, value_counts)
    buf = pa.py_buffer(memoryview(data)[start:end])
    try:
        kept, junk, junk_comments = buf, Counter[str](), 0
        if filter_width:
            kept, junk, junk_comments = _keep_width(buf, delimiter, width, value_counts)
        if not data.isascii():
            raise _Fallback  # corrupted bytes: only the robust path sanitises them
        if kept.size:
            parsed = _fast(kept, delimiter, width, value_counts, n_keep)
        else:
            parsed = _empty(n_keep, Counter(), 0)
        parsed.dropped.update(junk)
        parsed.comment_lines += junk_comments
    except (_Fallback, pa.ArrowInvalid):
        parsed = _robust(buf, value_counts, n_keep)  # from the untouched buffer
    parsed.dropped.update(dropped)
    parsed.dropped = +parsed.dropped  # only the reasons that occurred
    parsed.comment_lines += comments
    return parsed


def _sniff(sample: list[str], value_counts: tuple[int, ...]) -> tuple[str, int, bool]:
    """Delimiter and width of the data rows, from a sample of them, and whether rows of other
    widths were seen (then the byte-level junk filter runs first)."""
    commas = [ln for ln in sample if any(map(_DECIMAL_COMMA_RE.fullmatch, ln.split()[1:]))]
    if 2 * len(commas) > len(sample):
        raise _DecimalComma(commas[0].strip())
    delimiter = "," if "," in sample[0] else ("\t" if "\t" in sample[0] else " ")
    counts = Counter(len(line.replace(",", " ").split()) - 1 for line in sample)
    accepted = [c for c in value_counts if counts.get(c)]
    width = max(accepted, key=lambda c: counts[c]) if accepted else max(value_counts)
    return delimiter, width, any(c != width for c in counts)


#: Bytes of the file's end read to judge its last line (and the line before it).
_TAIL_BYTES = 1 << 16


def _parse_blocks(
    fh: BinaryIO,
    size: int,
    value_counts: tuple[int, ...],
    n_keep: int,
    rows: RowFilter | None,
    block_bytes: int,
) -> ParsedText | None:
    """The fast path over blocks of whole lines; the same result as :func:`_parse_whole`, or
    ``None`` when the file needs the whole-file parse (the robust path, a first data line or
    a last line that does not sit where a block can judge it, a line longer than a block)."""
    fd = fh.fileno()
    tail = os.pread(fd, min(size, _TAIL_BYTES), size - min(size, _TAIL_BYTES))
    end = size
    # binary bytes at the end: the text ends before them, where a block finds them
    binary_tail = binary_start(tail) is not None
    binary_at = None
    if not binary_tail and not tail.endswith(b"\n"):
        cut = tail.rfind(b"\n") + 1
        if tail.rfind(b"\n", 0, max(cut - 1, 0)) < 0:
            return None  # the line before the last is not wholly in the tail
        end = size - len(tail) + _complete_end(tail)
        if not tail[end - (size - len(tail)) :].isascii():
            return None
    dropped: Counter[str] = Counter({"truncated_line": int(end < size)})
    out = _Rows(n_keep)
    comments = 0
    fmt: tuple[str, int, bool] | None = None
    pos = 0
    buffer = bytearray(min(block_bytes, end))  # one for every block: no fresh pages each time
    while pos < end:
        n = min(len(buffer), end - pos)
        if os.preadv(fd, [memoryview(buffer)[:n]], pos) != n:
            return None  # the file shrank while it was read
        run, _ = _binary_scan(memoryview(buffer)[:n], more=pos + n < end)
        if run is not None:  # the text ends at its last newline before the binary bytes
            binary_at = pos + run
            n = buffer.rfind(b"\n", 0, run) + 1
            dropped["truncated_line"] += int(bool(buffer[n:run].strip()))
            end = pos + n
            if n == 0:
                break
        cut = n if pos + n == end else buffer.rfind(b"\n", 0, n) + 1
        if cut == 0:
            return None  # a line longer than a block
        block = memoryview(buffer)[:cut]
        if np.frombuffer(block, np.uint8).max() >= 128:
            return None  # not ASCII: only the robust path sanitises such bytes
        start = 0
        if fmt is None:
            start, comments, sample = _first_data_line(buffer, cut)
            if start + 64 * _SNIFF_LINES > cut:
                return None  # the sample would reach past the first block
            fmt = _sniff(sample, value_counts)
        delimiter, width, filter_width = fmt
        kept = pa.py_buffer(block)[start:]
        try:
            if filter_width:
                kept, junk, junk_comments = _keep_width(kept, delimiter, width, value_counts)
                dropped.update(junk)
                comments += junk_comments
            if kept.size:
                table, bad, table_comments = _fast_table(kept, delimiter, width, value_counts)
                dropped.update(bad)
                comments += table_comments
                # the rows per byte so far tell the rows of the whole text, when it is known
                seen = pos + cut
                known = not binary_tail and binary_at is None
                out.append(table, n_keep, rows, dropped, (size if known else seen) / seen)
        except (_Fallback, pa.ArrowInvalid):
            return None
        del kept, block
        pos += cut
    t_int, values = out.result()
    return ParsedText(t_int, None, values, +dropped, comments, binary_at)


class _Rows:
    """The growing result of a blocked parse: arrays sized from the first blocks' rows per byte
    (with a margin; grown by half when that is short), trimmed to the rows at the end."""

    def __init__(self, n_keep: int) -> None:
        self.n = 0
        self.t = np.empty(0, np.int64)
        self.values = np.empty((0, n_keep))

    def append(
        self,
        table: pa.Table,
        n_keep: int,
        rows: RowFilter | None,
        dropped: Counter[str],
        growth: float,
    ) -> None:
        t, values = _stamps_and_values(table, n_keep)
        if rows is not None:
            t, _, values, bad = rows(t, None, values)
            dropped.update(bad)
        m = len(t)
        if self.n + m > len(self.t):
            need = self.n + m
            capacity = max(int(need * growth * 1.05), int(len(self.t) * 1.5), need)
            grown_t, grown_values = np.empty(capacity, np.int64), np.empty((capacity, n_keep))
            grown_t[: self.n], grown_values[: self.n] = self.t[: self.n], self.values[: self.n]
            self.t, self.values = grown_t, grown_values
        self.t[self.n : self.n + m] = t
        self.values[self.n : self.n + m] = values
        self.n += m

    def result(self) -> tuple[np.ndarray, np.ndarray]:
        # shrinking in place: realloc keeps the rows and returns the margin's pages
        self.t.resize(self.n, refcheck=False)
        self.values.resize((self.n, self.values.shape[1]), refcheck=False)
        return self.t, self.values


@contextmanager
def _open_input(path: Path) -> Iterator[BinaryIO]:
    """``path`` opened for reading, or one line naming it when it cannot be opened or is too
    big for the memory a whole-file parse may need."""
    try:
        fh = path.open("rb")
    except OSError as exc:
        raise _unreadable(path, exc) from None
    with fh:
        size = os.fstat(fh.fileno()).st_size
        available = available_memory()
        if available is not None and size * PARSE_MEMORY_FACTOR > available:
            size = _text_size(path, fh, size)  # binary bytes after the text are not read
        if available is not None and size * PARSE_MEMORY_FACTOR > available:
            raise IngestError(
                f"file of {size / 2**30:.1f} GiB is too big to parse on this machine "
                f"({available / 2**30:.1f} GiB of memory available, about "
                f"{PARSE_MEMORY_FACTOR}x the file is needed)",
                path=path,
                hint="split the recording, or run on a machine with more memory",
            )
        try:
            head = os.pread(fh.fileno(), _HEAD_BYTES, 0)
        except OSError as exc:
            raise _unreadable(path, exc) from None
        wide = _wide_text(head)
        if wide is not None:
            raise IngestError(
                f"holds {wide} text (every character {wide[4:]} bits)",
                path=path,
                expected="ASCII or UTF-8 text, as the recorder apps write",
                hint=f"convert it to UTF-8 (iconv -f {wide} -t UTF-8)",
            )
        if b"\r" in head and b"\n" not in head:
            raise IngestError(
                "its lines end with a carriage return alone (old Mac line endings): it reads "
                "as one line",
                path=path,
                expected="lines ending with a newline (or CR LF)",
                hint=f"convert it: tr '\\r' '\\n' < {path.name} > fixed.txt",
            )
        yield fh


def _wide_text(head: bytes) -> str | None:
    """``"UTF-32"`` or ``"UTF-16"`` when ``head`` starts with that encoding's byte-order mark
    (UTF-32's first: its little-endian one starts with UTF-16's), or reads as ASCII text in it
    without one (a NUL in every byte of each character but one, the same one throughout, which
    holds text); else ``None``. Binary bytes are not text of any width."""
    if head.startswith(_UTF32_BOMS):
        return "UTF-32"
    if head.startswith(_UTF16_BOMS):
        return "UTF-16"
    for width in (4, 2):
        n = len(head) // width
        if n < 2:
            continue
        chars = np.frombuffer(head, dtype=np.uint8, count=n * width).reshape(n, width)
        lanes = np.flatnonzero(np.any(chars != 0, axis=0))
        if len(lanes) != 1:
            continue
        text = chars[:, lanes[0]]
        if np.all(text > 0) and not _BINARY_BYTE[text].any():
            return f"UTF-{8 * width}"
    return None


def _read_text(path: Path, fh: BinaryIO) -> tuple[bytearray, int | None]:
    """The file's text, without the UTF-8 byte-order mark an editor may put first (it would
    make the first line unparseable): all of it, or, when binary bytes end the text (see
    :data:`BINARY_RUN_BYTES`), up to them, and their offset. Nothing past them is read."""
    fd = fh.fileno()
    data = bytearray()
    binary_at = None
    look = 0  # the text before is judged
    try:
        while True:
            chunk = os.pread(fd, _READ_BYTES, len(data))
            data += chunk
            run, done = _binary_scan(memoryview(data)[look:], more=bool(chunk))
            if run is not None:
                binary_at = look + run
                del data[binary_at:]
                break
            if not chunk:
                break
            look += done
    except OSError as exc:
        raise _unreadable(path, exc) from None
    if data.startswith(_UTF8_BOM):
        del data[: len(_UTF8_BOM)]
    return data, binary_at


def _refuse_text_after(path: Path, fh: BinaryIO, size: int, binary_at: int) -> None:
    """Refuse a file whose binary bytes at ``binary_at`` are followed by text again at its end
    (its last bytes all text): damage inside the file, where stopping would lose the rows
    after it."""
    n = min(size, BINARY_RUN_BYTES)
    try:
        last = os.pread(fh.fileno(), n, size - n)
    except OSError as exc:
        raise _unreadable(path, exc) from None
    raw = np.frombuffer(last, dtype=np.uint8)
    bad = _BINARY_BYTE[raw]
    first = int(np.argmax(bad))
    if bad.any() and _judge_stretch(raw, first, more=False, utf8_only=True) is None:
        return  # the file ends in binary bytes: a tail, nothing after the text
    raise IngestError(
        f"binary bytes (NUL or no text) from byte {binary_at} with text again after them "
        f"before the end of the file ({size} bytes): the file is damaged inside, and the "
        "rows after the damage would be lost",
        path=path,
        expected="a text file",
        hint="copy the file from the phone again, or remove the binary bytes (for NUL bytes: "
        f"tr -d '\\000' < {path.name} > fixed.txt)",
    )


def _text_size(path: Path, fh: BinaryIO, size: int) -> int:
    """Bytes of the file's text: up to binary bytes that end it, or all ``size`` of them; read
    a chunk at a time, nothing kept."""
    pos = 0
    try:
        while chunk := os.pread(fh.fileno(), _READ_BYTES + BINARY_RUN_BYTES, pos):
            run, _ = _binary_scan(chunk, more=pos + len(chunk) < size)
            if run is not None:
                return pos + run
            pos += _READ_BYTES  # the chunks overlap: a run across two is seen whole
    except OSError as exc:
        raise _unreadable(path, exc) from None
    return size


_BINARY_BYTE = np.zeros(256, dtype=bool)
_BINARY_BYTE[:9] = _BINARY_BYTE[127:] = True


def binary_start(data: bytes | bytearray | memoryview) -> int | None:
    """Offset of the first binary byte of the first stretch of :data:`BINARY_RUN_BYTES` bytes
    of which at least half are binary (below TAB, DEL, above ASCII), unless the stretch is
    text in some encoding (see :func:`_judge_stretch`); ``None`` when there is none."""
    return _binary_scan(data, more=False)[0]


def _binary_scan(data: bytes | bytearray | memoryview, *, more: bool) -> tuple[int | None, int]:
    """What :func:`binary_start` finds, and the offset from which ``data`` is not judged yet
    (stretches starting there are looked at again when more data follows: ``more``, a chunk
    of a file, leaves a stretch that runs to the end of ``data`` undecided). One look at the
    extremes clears plain ASCII text; the rest is looked at a piece of :data:`_SCAN_BYTES` at a
    time, so the temporaries stay small whatever ``data`` holds."""
    raw = np.frombuffer(data, dtype=np.uint8)
    done = max(0, len(raw) - BINARY_RUN_BYTES + 1)  # a later stretch is not whole in ``data``
    if len(raw) < BINARY_RUN_BYTES or (raw.min() >= 9 and raw.max() < 127):
        return None, done
    pos = 0
    while pos <= len(raw) - BINARY_RUN_BYTES:  # over pieces, and lines of non-ASCII text
        hit = _dense_start(raw[pos : pos + _SCAN_BYTES + BINARY_RUN_BYTES - 1])
        if hit is None:
            pos += _SCAN_BYTES
            continue
        first = pos + hit
        end = _judge_stretch(raw, first, more)
        if end is None:
            return first, first
        if end < 0:
            return None, pos  # undecided: looked at again from ``pos``, found again the same
        pos = end + 1
    return None, min(pos, done)


def _dense_start(part: np.ndarray) -> int | None:
    """The first binary byte of the first stretch of :data:`BINARY_RUN_BYTES` bytes of
    ``part`` at least half binary, if any."""
    if part.min() >= 9 and part.max() < 127:
        return None
    bad = _BINARY_BYTE[part]
    count = np.cumsum(bad, dtype=np.int32)
    window = count[BINARY_RUN_BYTES - 1 :] - np.concatenate([[0], count[:-BINARY_RUN_BYTES]])
    hits = np.flatnonzero(window >= BINARY_RUN_BYTES // 2)
    if len(hits) == 0:
        return None
    first = int(hits[0])
    return first + int(np.argmax(bad[first : first + BINARY_RUN_BYTES]))


def _judge_stretch(
    raw: np.ndarray, start: int, more: bool, *, utf8_only: bool = False
) -> int | None:
    """Whether the dense stretch from the non-ASCII byte ``raw[start]`` is text: the index of
    its line's end when it is, ``None`` when it is binary bytes, -1 when ``more`` data would
    tell. Text has no control byte below TAB nor DEL (up to its line's end, and in the
    stretch's :data:`BINARY_RUN_BYTES`) and reaches a newline within :data:`_LINE_BYTES`,
    whatever its encoding (a comment in Latin-1, CP1251, GBK, ...), or is valid UTF-8 up to
    the end of ``raw`` (whose last character may be cut off) or a newline within
    :data:`_SCAN_BYTES`. NUL bytes, erased flash (0xFF, no newline) and random bytes are not.
    ``utf8_only``: the newline rule for other encodings is not applied (a file's last bytes,
    where a short stretch of random bytes can pass it)."""
    piece = raw[start : start + _SCAN_BYTES]
    nl = np.flatnonzero(piece == 10)
    end = start + (int(nl[0]) if len(nl) else len(piece))
    part = raw[max(start - 3, 0) : max(end, start + BINARY_RUN_BYTES)]
    if np.any(part < 9) or np.any(part == 127):
        return None
    if len(nl) and nl[0] < _LINE_BYTES and not utf8_only:
        return end
    text = raw[max(start - 3, 0) : end].tobytes()
    leads = [i for i in range(min(4, len(text))) if text[i] < 0x80 or text[i] >= 0xC0]
    try:
        if leads:
            codecs.getincrementaldecoder("utf-8")().decode(text[leads[0] :], final=False)
            return end
    except UnicodeDecodeError:
        pass
    return -1 if more and not len(nl) and len(raw) - start < _LINE_BYTES else None


def _unreadable(path: Path, exc: OSError) -> IngestError:
    return IngestError(
        f"cannot be read ({exc.strerror or exc})",
        path=path,
        hint="check the file's permissions and the disk",
    )


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation (Linux ``MemAvailable``), if known."""
    try:
        with open("/proc/meminfo", "rb") as fh:
            for line in fh:
                if line.startswith(b"MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _empty(n_keep: int, dropped: Counter[str], comments: int) -> ParsedText:
    return ParsedText(np.empty(0, np.int64), None, np.empty((0, n_keep)), dropped, comments)


def _complete_end(data: bytes | bytearray) -> int:
    """Length of ``data`` without a last line that was cut off mid-write.

    Recorders terminate every row with a newline, so a final line without one was interrupted.
    It is still kept when it has as many tokens as the row before it and no value shorter in
    decimals than that row's (a file written by a tool that omits the final newline).
    """
    if not data or data.endswith(b"\n"):
        return len(data)
    cut = data.rfind(b"\n") + 1
    last = data[cut:].decode("utf-8", "replace").split()
    prev_start = data.rfind(b"\n", 0, max(cut - 1, 0)) + 1
    prev = data[prev_start:cut].decode("utf-8", "replace").split()
    if not last:
        return len(data)
    if len(last) != len(prev) or prev[0].startswith("#"):
        return cut
    for a, b in zip(last[1:], prev[1:], strict=True):
        if len(a.partition(".")[2]) < len(b.partition(".")[2]):
            return cut
    return len(data)


def _first_data_line(data: bytes | bytearray, end: int) -> tuple[int, int, list[str]]:
    """Offset of the first data line, the number of comment lines before it, and a sample."""
    pos = 0
    comments = 0
    while pos < end:
        nl = data.find(b"\n", pos, end)
        stop = end if nl < 0 else nl
        line = data[pos:stop].strip()
        if line and not line.startswith(b"#"):
            break
        comments += bool(line)
        pos = stop + 1
    if pos >= end:
        return end, comments, []
    head = data[pos : min(end, pos + 64 * _SNIFF_LINES)].decode("utf-8", "replace").splitlines()
    sample = [ln for ln in head[:_SNIFF_LINES] if ln.strip() and not ln.lstrip().startswith("#")]
    return pos, comments, sample


def _keep_width(
    buf: pa.Buffer, delimiter: str, width: int, value_counts: tuple[int, ...]
) -> tuple[pa.Buffer, Counter[str], int]:
    """Drop the rows of another width from an interleaved file with byte-level numpy.

    pyarrow calls back into Python for every row of the wrong width, which costs more than the
    whole parse when junk rows outnumber data rows (real pose files). Counting delimiters per
    line on the raw bytes selects the rows of the expected width at memory speed instead.
    """
    raw = np.frombuffer(buf, dtype=np.uint8)
    if len(raw) == 0:
        return buf, Counter(), 0
    ends = np.flatnonzero(raw == 10)
    if len(ends) == 0 or ends[-1] != len(raw) - 1:
        ends = np.append(ends, len(raw))
    starts = np.concatenate([[0], ends[:-1] + 1])
    is_delim = raw == ord(delimiter)
    delims = np.flatnonzero(is_delim)
    n_delims = np.diff(np.searchsorted(delims, ends), prepend=0)  # per line: ends are no delimiter
    lengths = ends - starts
    first = raw[np.minimum(starts, len(raw) - 1)]
    blank = lengths == 0
    comment = ~blank & (first == ord("#"))
    keep = ~blank & ~comment & (n_delims == width)
    other = ~blank & ~comment & ~keep
    if np.any(np.isin(n_delims[other], value_counts)):
        raise _Fallback  # another accepted width: needs the robust path
    # A delimiter at either end or doubled would make the delimiter count lie about the width.
    last = raw[np.maximum(ends - 1, 0)]
    if np.any((first == ord(delimiter)) | (last == ord(delimiter)) | (last == 13)):
        raise _Fallback
    if np.any(is_delim[1:] & is_delim[:-1]):
        raise _Fallback
    byte_keep = np.repeat(keep, lengths + 1)[: len(raw)]
    kept = pa.py_buffer(raw[byte_keep].tobytes())
    return kept, Counter({"wrong_column_count": int(other.sum())}), int(comment.sum())


def _fast(
    buf: pa.Buffer, delimiter: str, width: int, value_counts: tuple[int, ...], n_keep: int
) -> ParsedText:
    table, dropped, comments = _fast_table(buf, delimiter, width, value_counts)
    t, values = _stamps_and_values(table, n_keep)
    return ParsedText(t, None, values, dropped, comments)


def _stamps_and_values(table: pa.Table, n_keep: int) -> tuple[np.ndarray, np.ndarray]:
    """The stamp column and the first ``n_keep`` value columns of a parsed table, as arrays."""
    t = table.column("t").to_numpy()
    values = np.empty((len(t), n_keep))
    for i in range(n_keep):
        values[:, i] = table.column(i + 1).to_numpy()
    return t, values


def _fast_table(
    buf: pa.Buffer, delimiter: str, width: int, value_counts: tuple[int, ...]
) -> tuple[pa.Table, Counter[str], int]:
    """pyarrow's CSV reader over rows of ``width`` values: the table, the rows of other widths
    it skipped and the comment lines among them."""
    names = ["t", *(f"v{i}" for i in range(width))]
    dropped: Counter[str] = Counter()
    comments = 0
    needs_robust = False

    def on_invalid(row: pacsv.InvalidRow) -> str:
        nonlocal comments, needs_robust
        text = row.text or ""
        if text.lstrip().startswith("#"):
            comments += 1
        elif len(text.replace(",", " ").split()) - 1 in value_counts:
            needs_robust = True  # an accepted width the fixed-width reader cannot hold
        else:
            dropped["wrong_column_count"] += 1
        return "skip"

    table = pacsv.read_csv(
        pa.BufferReader(buf),
        read_options=pacsv.ReadOptions(column_names=names, block_size=1 << 24),
        parse_options=pacsv.ParseOptions(
            delimiter=delimiter, quote_char=False, invalid_row_handler=on_invalid
        ),
        convert_options=pacsv.ConvertOptions(
            column_types={"t": pa.int64(), **{n: pa.float64() for n in names[1:]}},
            null_values=[],
            strings_can_be_null=False,
        ),
    )
    if needs_robust:
        raise _Fallback
    return table, dropped, comments


def _robust(buf: pa.Buffer, value_counts: tuple[int, ...], n_keep: int) -> ParsedText:
    lines = _text_lines(buf)
    dropped: Counter[str] = Counter()
    stripped = pc.utf8_trim_whitespace(lines)
    is_comment = pc.starts_with(stripped, "#")
    is_blank = pc.equal(pc.utf8_length(stripped), 0)
    comments = int(pc.sum(is_comment).as_py() or 0)
    tokens = pc.utf8_split_whitespace(pc.replace_substring(stripped, ",", " "))
    n_values = pc.subtract(pc.list_value_length(tokens), 1)
    data_rows = pc.invert(pc.or_(is_comment, is_blank))
    width_ok = pc.is_in(n_values, value_set=pa.array(value_counts, pa.int32()))
    dropped["wrong_column_count"] += int(
        pc.sum(pc.and_(data_rows, pc.invert(width_ok))).as_py() or 0
    )
    kept = pc.filter(tokens, pc.and_(data_rows, width_ok))
    t_tok = pc.list_element(kept, 0)
    v_tok = [pc.list_element(kept, i + 1) for i in range(n_keep)]
    ok = pc.match_substring_regex(t_tok, _DECIMAL_RE)
    for col in v_tok:
        ok = pc.and_(ok, pc.match_substring_regex(col, _NUMBER_RE, ignore_case=True))
    dropped["unparseable"] += int(pc.sum(pc.invert(ok)).as_py() or 0)
    fits = pc.match_substring_regex(t_tok, _INT64_WHOLE_RE)  # beyond int64 in any unit
    dropped["bad_timestamp"] += int(pc.sum(pc.and_(ok, pc.invert(fits))).as_py() or 0)
    ok = pc.and_(ok, fits)
    t_tok = pc.filter(t_tok, ok)
    values = np.column_stack(
        [np.asarray(pc.cast(pc.filter(c, ok), pa.float64())) for c in v_tok]
    ).reshape(-1, n_keep)
    t_int, t_frac = _exact_decimal(t_tok)
    return ParsedText(t_int, t_frac, values, dropped, comments)


def _text_lines(buf: pa.Buffer) -> pa.Array:
    """Every line of ``buf`` as one string array, built on the bytes without a CSV reader.

    Bytes that cannot be part of a number row (non-ASCII, control characters: a corrupted file)
    become ``?`` so that every line is valid text and fails the numeric checks instead.
    """
    raw = np.frombuffer(buf, dtype=np.uint8)
    bad = (raw >= 128) | ((raw < 32) & (raw != 9) & (raw != 10) & (raw != 13))
    if bad.any():
        raw = np.where(bad, np.uint8(ord("?")), raw)
    ends = np.flatnonzero(raw == 10) + 1
    if len(ends) == 0 or ends[-1] != len(raw):
        ends = np.append(ends, len(raw))
    offsets = np.concatenate([[0], ends]).astype(np.int64)
    data = pa.py_buffer(raw.tobytes()) if bad.any() else buf
    return pa.Array.from_buffers(pa.large_string(), len(ends), [None, pa.py_buffer(offsets), data])


def _exact_decimal(tokens: pa.ChunkedArray | pa.Array) -> tuple[np.ndarray, np.ndarray | None]:
    """Split decimal strings into an int64 integer part and the fraction in units of 1e-9
    (``None`` when every string is an integer)."""
    if len(tokens) == 0:
        return np.empty(0, np.int64), None
    tokens = pc.utf8_ltrim(tokens, characters="+")  # Arrow's integer cast refuses a plus sign
    if pc.all(pc.match_substring_regex(tokens, _INTEGER_RE)).as_py():
        return np.asarray(pc.cast(tokens, pa.int64())), None
    parts = pc.extract_regex(tokens, r"^(?P<whole>[+-]?\d+)(?:\.(?P<frac>\d*))?$")
    whole = pc.struct_field(parts, "whole")
    frac = pc.utf8_slice_codeunits(pc.utf8_rpad(pc.struct_field(parts, "frac"), 9, "0"), 0, 9)
    t_int = np.asarray(pc.cast(whole, pa.int64()))
    t_frac = np.asarray(pc.cast(frac, pa.int64()))
    t_frac = np.where(np.asarray(pc.starts_with(whole, "-")), -t_frac, t_frac)
    return t_int, t_frac.astype(np.int64)
