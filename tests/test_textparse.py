"""The fast and the robust parsing paths agree; the junk-row filter agrees with plain Python."""

from __future__ import annotations

import tracemalloc
from collections import Counter
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from collector.core.errors import IngestError
from collector.io.textparse import _fast, _keep_width, _parse_blocks, _robust, parse_stream_text

values = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False, allow_infinity=False)
row = st.tuples(st.integers(0, 2**62), st.lists(values, min_size=1, max_size=8))


def _text(rows: list[tuple[int, list[float]]]) -> bytes:
    return "".join(f"{t} " + " ".join(f"{v:.6f}" for v in vs) + "\n" for t, vs in rows).encode()


@settings(max_examples=60, deadline=None)
@given(st.lists(row, min_size=1, max_size=60))
def test_fast_and_robust_paths_agree(rows: list[tuple[int, list[float]]]) -> None:
    buf = pa.py_buffer(_text(rows))
    width = 3
    fast = _fast(buf, " ", width, (width,), width)
    robust = _robust(buf, (width,), width)
    expected = [(t, vs) for t, vs in rows if len(vs) == width]
    for parsed in (fast, robust):
        assert parsed.rows == len(expected)
        assert parsed.dropped.get("wrong_column_count", 0) == len(rows) - len(expected)
        np.testing.assert_array_equal(parsed.t_int, [t for t, _ in expected])
        want = np.array([vs for _, vs in expected]).reshape(-1, width)
        np.testing.assert_allclose(parsed.values, want, atol=1e-6)


@settings(max_examples=60, deadline=None)
@given(st.lists(row, min_size=1, max_size=60))
def test_byte_level_width_filter_matches_plain_python(rows: list[tuple[int, list[float]]]) -> None:
    buf = pa.py_buffer(_text(rows))
    kept, dropped, comments = _keep_width(buf, " ", 7, (7,))
    expected = [line for line in _text(rows).decode().splitlines() if len(line.split()) == 8]
    assert kept.to_pybytes().decode().splitlines() == expected
    assert dropped["wrong_column_count"] == len(rows) - len(expected)
    assert comments == 0


def test_fractional_second_stamps_convert_exactly(tmp_path: Path) -> None:
    path = tmp_path / "acce.txt"
    path.write_text("1724943314.123456789 1 2 3\n1724943314.5 1 2 3\n-3.25 1 2 3\n")
    parsed = parse_stream_text(path, (3,), 3)
    np.testing.assert_array_equal(parsed.t_int, [1724943314, 1724943314, -3])
    np.testing.assert_array_equal(parsed.t_frac_e9, [123456789, 500000000, -250000000])


def test_stamps_with_a_plus_sign_parse_as_without(tmp_path: Path) -> None:
    path = tmp_path / "acce.txt"
    for rows, fractions in (
        ("+10 1 2 3\n20 +4 5 6\n", None),
        ("+10.25 1 2 3\n20 4 5 6\n", [25e7, 0]),
    ):
        path.write_text(rows)
        parsed = parse_stream_text(path, (3,), 3)
        np.testing.assert_array_equal(parsed.t_int, [10, 20])
        np.testing.assert_array_equal(parsed.values, [[1, 2, 3], [4, 5, 6]])
        if fractions is None:
            assert parsed.t_frac_e9 is None
        else:
            np.testing.assert_array_equal(parsed.t_frac_e9, fractions)


@pytest.mark.parametrize("block_bytes", [1 << 20, 4096])
def test_numbers_with_a_decimal_comma_are_one_line_naming_the_file(
    tmp_path: Path, block_bytes: int
) -> None:
    """A phone in a language with a decimal comma: not rows of the wrong width, nor values cut
    in two at the comma."""
    path = tmp_path / "acce.txt"
    path.write_text("# h\n" + "".join(f"{10 + i} 0,{i:06d} -9,81 1,5\n" for i in range(2000)))
    with pytest.raises(IngestError, match="decimal comma") as err:
        parse_stream_text(path, (3,), 3, block_bytes=block_bytes)
    assert str(path) in err.value.one_line() and "'10 0,000000 -9,81 1,5'" in err.value.one_line()
    path.write_text("".join(f"{10 + i},0.5,1.5,2.5\n" for i in range(2000)))  # commas between
    assert parse_stream_text(path, (3,), 3, block_bytes=block_bytes).rows == 2000


def test_commas_tabs_and_padding_are_understood(tmp_path: Path) -> None:
    for sep in [",", "\t", "  "]:
        path = tmp_path / "f.txt"
        path.write_text(f"# h\n10{sep}1{sep}2{sep}3\n20{sep}4{sep}5{sep}6 \n")
        parsed = parse_stream_text(path, (3,), 3)
        np.testing.assert_array_equal(parsed.t_int, [10, 20])
        np.testing.assert_array_equal(parsed.values, [[1, 2, 3], [4, 5, 6]])


@pytest.mark.parametrize("header", ["# Created at 1718940155905\n", ""])
def test_a_utf8_byte_order_mark_is_not_a_row(tmp_path: Path, header: str) -> None:
    """An editor's byte-order mark before the first line: the header stays a comment and the
    first data row is kept, in a file of one block and in a file of many."""
    text = header + "".join(f"{1000 + 2 * i} {i}.5 -1.25 9.81\n" for i in range(3000))
    plain, marked = tmp_path / "plain.txt", tmp_path / "marked.txt"
    plain.write_text(text)
    marked.write_bytes(b"\xef\xbb\xbf" + text.encode())
    for block_bytes in (1 << 20, 4096):
        want = parse_stream_text(plain, (3,), 3, block_bytes=block_bytes)
        got = parse_stream_text(marked, (3,), 3, block_bytes=block_bytes)
        assert got.rows == 3000 and got.dropped == want.dropped == Counter()
        assert got.comment_lines == want.comment_lines == bool(header)
        np.testing.assert_array_equal(got.t_int, want.t_int)
        np.testing.assert_array_equal(got.values, want.values)


def test_file_whose_rows_all_have_the_wrong_width(tmp_path: Path) -> None:
    path = tmp_path / "pose.txt"
    path.write_text("# h\n" + "".join(f"{i} 1 2 3\n" for i in range(50)))
    parsed = parse_stream_text(path, (7,), 7)
    assert parsed.rows == 0
    assert parsed.dropped == {"wrong_column_count": 50}


def test_junk_filter_falls_back_without_double_counting(tmp_path: Path) -> None:
    """A row of an accepted but unexpected width sends the file to the robust path."""
    path = tmp_path / "rv.txt"
    rows = [f"{i} 0 0 0 1\n" for i in range(20)] + ["99 0 0 0 1 3\n", "100 1 2\n"]
    path.write_text("".join(rows))
    parsed = parse_stream_text(path, (4, 5), 4)
    assert parsed.rows == 21
    assert parsed.dropped == {"wrong_column_count": 1}


def test_robust_path_keeps_epoch_nanosecond_stamps() -> None:
    """19-digit stamps (epoch ns, 1.7e18) fit int64: the robust path must not drop them."""
    buf = pa.py_buffer(b"1724943314123456789 1 2 3\n9999999999999999999 1 2 3\n")
    parsed = _robust(buf, (3,), 3)
    np.testing.assert_array_equal(parsed.t_int, [1724943314123456789])
    assert parsed.dropped["bad_timestamp"] == 1


# --- blocks of lines: the same result as the whole-file parse -------------------------------

#: Small enough that the test files span many blocks, large enough for the sniffed sample.
BLOCK = 1 << 15


HAZARDS = ("junk", "comments", "blank", "crlf", "truncated", "unterminated", "comma", "frac",
           "non_ascii", "accepted_width", "nan", "long_header")  # fmt: skip


def _stream_file(
    seed: int, width: int = 3, n: int = 4000, **forced: bool
) -> tuple[bytes, dict[str, bool]]:
    """``n`` rows of ``t v1 .. v<width>`` (about 45 bytes each) with the hazards of a seed's
    choosing (or ``forced``)."""
    rng = np.random.default_rng(seed)
    hazards = {name: bool(rng.random() < 0.25) for name in HAZARDS} | forced
    t = np.cumsum(rng.integers(1_900_000, 2_100_000, n)) + 10**15
    lines = []
    for i in range(n):
        stamp = f"{t[i] / 1e9:.9f}" if hazards["frac"] and i > n // 2 else str(t[i])
        vals = [f"{v:.6f}" for v in rng.normal(0, 3, width)]
        if hazards["nan"] and i % 997 == 5:
            vals[0] = "nan"
        lines.append(" ".join([stamp, *vals]))
        if hazards["junk"] and i % 3 == 0:
            lines.append(" ".join([str(t[i]), *vals[: width - 1]]))  # a row of another width
        if hazards["accepted_width"] and i == 3000:
            lines.append(" ".join([str(t[i]), *vals, "1.0"]))
        if hazards["comments"] and i % 500 == 7:
            lines.append("# a comment")
        if hazards["blank"] and i % 700 == 3:
            lines.append("")
        if hazards["non_ascii"] and i == 2500:
            lines[-1] += " \u00e9"
    if hazards["comma"]:
        lines = [ln.replace(" ", ",") for ln in lines]
    header = ["# Created at 1701877710415"] * (400 if hazards["long_header"] else 1)
    end = "\r\n" if hazards["crlf"] else "\n"
    text = end.join(header + lines) + end
    if hazards["truncated"]:
        text += lines[-1][: len(lines[-1]) // 2]  # cut off mid-write
    elif hazards["unterminated"]:
        text = text[: -len(end)]  # a complete last line without its newline
    return text.encode(), hazards


def _same(a, b) -> None:
    np.testing.assert_array_equal(a.t_int, b.t_int)
    assert (a.t_frac_e9 is None) == (b.t_frac_e9 is None)
    if a.t_frac_e9 is not None:
        np.testing.assert_array_equal(a.t_frac_e9, b.t_frac_e9)
    assert a.values.tobytes() == b.values.tobytes()
    assert a.values.shape == b.values.shape
    assert a.dropped == b.dropped
    assert a.comment_lines == b.comment_lines


@pytest.mark.parametrize("seed", range(60))
def test_blocks_of_lines_parse_as_the_whole_file(tmp_path: Path, seed: int) -> None:
    """Whatever the hazards, blocks give the whole-file result; only those that need the robust
    path (fractional stamps, corrupted bytes, a second accepted width, CRLF rows among junk
    rows) send the file to the whole-file parse."""
    text, hazards = _stream_file(seed)
    path = tmp_path / "acce.txt"
    path.write_bytes(text)
    whole = parse_stream_text(path, (3, 4), 3, block_bytes=len(text))
    for block in (BLOCK, BLOCK + 7, 3 * BLOCK):
        _same(parse_stream_text(path, (3, 4), 3, block_bytes=block), whole)
    robust = (
        hazards["frac"]
        or hazards["non_ascii"]
        or hazards["accepted_width"]
        or (hazards["crlf"] and hazards["junk"])
    )
    with path.open("rb") as fh:
        blocked = _parse_blocks(fh, len(text), (3, 4), 3, None, BLOCK)
    if not (hazards["comma"] and hazards["truncated"]):
        # (with commas the last-line check splits on whitespace, keeps the cut-off line, and
        # where that ends the path depends: a trailing delimiter needs the robust one)
        assert (blocked is None) == robust


def test_blocks_are_used_for_the_files_real_recorders_write(tmp_path: Path) -> None:
    """Junk rows, comments and a truncated last line stay on the blocked path (not a silent
    fall-back to the whole file), with every block's rows and counts."""
    text, _ = _stream_file(0, **dict.fromkeys(HAZARDS, False))
    lines = text.decode().splitlines(keepends=True)
    junk = "".join(ln + f"{i} 1 2\n# c\n" for i, ln in enumerate(lines)) + "123 4"
    path = tmp_path / "pose.txt"
    path.write_text(junk)
    with path.open("rb") as fh:
        size = path.stat().st_size
        blocked = _parse_blocks(fh, size, (3,), 3, None, BLOCK)
    assert blocked is not None
    _same(blocked, parse_stream_text(path, (3,), 3, block_bytes=size))
    assert blocked.dropped == {"wrong_column_count": len(lines), "truncated_line": 1}


def test_a_row_filter_sees_each_block_and_counts_add_up(tmp_path: Path) -> None:
    text, _ = _stream_file(3, **dict.fromkeys(HAZARDS, False) | {"junk": True, "nan": True})
    path = tmp_path / "acce.txt"
    path.write_bytes(text)
    calls = []

    def positive_first(t, frac, values):
        calls.append(len(t))
        keep = values[:, 0] > 0
        return (
            t[keep],
            None if frac is None else frac[keep],
            values[keep],
            Counter(neg=int((~keep).sum())),
        )

    blocked = parse_stream_text(path, (3, 4), 3, positive_first, block_bytes=BLOCK)
    n_blocks = len(calls)
    whole = parse_stream_text(path, (3, 4), 3, positive_first, block_bytes=len(text))
    _same(blocked, whole)
    assert n_blocks > 3 and len(calls) == n_blocks + 1
    assert sum(calls[:n_blocks]) == calls[-1] == blocked.rows + blocked.dropped["neg"]


def test_a_blocked_parse_holds_one_block_besides_its_result(tmp_path: Path) -> None:
    """Python-side memory (the text, numpy's arrays) at its peak: the result plus a few blocks,
    not the whole text (the file is 40 blocks long)."""
    rows = 32_000
    text, _ = _stream_file(1, n=rows, **dict.fromkeys(HAZARDS, False))
    path = tmp_path / "acce.txt"
    path.write_bytes(text)
    block = len(text) // 40
    result_bytes = rows * (8 + 3 * 8)  # int64 stamps and three float64 values a row
    peaks = {}
    for name, size in (("blocks", block), ("whole", len(text))):
        tracemalloc.start()
        parsed = parse_stream_text(path, (3, 4), 3, block_bytes=size)
        peaks[name] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        del parsed
    assert peaks["blocks"] < 1.15 * result_bytes + 6 * block
    assert peaks["whole"] > len(text)  # the measure sees the whole text


# --- binary bytes end a stream's text ----------------------------------------------------------

FILLS = {
    "nul": lambda n: bytes(n),  # preallocated and never written
    "erased": lambda n: b"\xff" * n,  # erased flash
    "random": lambda n: np.random.default_rng(0).integers(0, 256, n, dtype=np.uint8).tobytes(),
}


def _counting_reads(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Bytes returned by each ``os.pread`` / ``os.preadv`` from now on."""
    import os

    reads: list[int] = []
    pread, preadv = os.pread, os.preadv

    def counted_pread(fd: int, n: int, offset: int) -> bytes:
        data = pread(fd, n, offset)
        reads.append(len(data))
        return data

    def counted_preadv(fd: int, buffers, offset: int) -> int:
        n = preadv(fd, buffers, offset)
        reads.append(n)
        return n

    monkeypatch.setattr(os, "pread", counted_pread)
    monkeypatch.setattr(os, "preadv", counted_preadv)
    return reads


def test_a_tail_of_random_bytes_is_a_tail_whatever_its_last_bytes(tmp_path: Path) -> None:
    """The file's last bytes decide whether text comes again after the binary bytes (damage
    inside, refused). A short stretch of random bytes can pass the newline rule that lets a
    Latin-1 comment be text: 6 of 400 random 4 KB tails were refused as damage inside."""
    text = b"".join(b"%d 0.1 0.2 0.3\n" % (1000 + i) for i in range(200))
    path = tmp_path / "magnet.txt"
    for seed in range(400):
        tail = np.random.default_rng(seed).integers(0, 256, 4096, dtype=np.uint8).tobytes()
        path.write_bytes(text + tail)
        parsed = parse_stream_text(path, (3,), 3)
        assert parsed.binary_at is not None and parsed.rows >= 199, seed


@pytest.mark.parametrize("fill", sorted(FILLS))
@pytest.mark.parametrize("block", [BLOCK, None], ids=["blocks", "whole"])
def test_binary_bytes_end_the_text_and_nothing_after_is_read(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fill: str, block: int | None
) -> None:
    """A tail of binary bytes after the rows: the rows before are the file's, the offset is
    reported, and the bytes read do not grow with the tail (a 2 GB tail of NULs took 6.5 GB
    of memory to count one truncated line)."""
    text, _ = _stream_file(2, **dict.fromkeys(HAZARDS, False))
    alone = tmp_path / "alone.txt"
    alone.write_bytes(text)
    want = parse_stream_text(alone, (3,), 3)
    read: dict[int, int] = {}
    for tail in (4 << 20, 24 << 20):
        path = tmp_path / f"magnet_{tail}.txt"
        path.write_bytes(text + FILLS[fill](tail))
        reads = _counting_reads(monkeypatch)
        parsed = parse_stream_text(path, (3,), 3, block_bytes=block or tail + len(text))
        monkeypatch.undo()
        read[tail] = sum(reads)
        # random bytes may begin with a few printable ones: a cut line before the binary
        start = parsed.binary_at or 0
        assert len(text) <= start <= len(text) + (0 if fill != "random" else 64)
        assert parsed.binary_bytes == len(text) + tail - start
        parsed.dropped -= Counter(truncated_line=int(start > len(text)))
        _same(parsed, want)
    if block is not None:
        assert read[4 << 20] == read[24 << 20] < len(text) + 2 * BLOCK + (256 << 10)
    else:
        assert max(read.values()) < len(text) + (2 << 20)


def test_the_default_blocks_stop_at_binary_bytes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A file longer than a default block whose text is a fraction of one: one block is read."""
    from collector.io.textparse import PARSE_BLOCK_BYTES

    text, _ = _stream_file(4, **dict.fromkeys(HAZARDS, False))
    path = tmp_path / "magnet.txt"
    path.write_bytes(text + bytes(3 * PARSE_BLOCK_BYTES))
    reads = _counting_reads(monkeypatch)
    parsed = parse_stream_text(path, (3,), 3)
    monkeypatch.undo()
    assert parsed.binary_at == len(text) and parsed.rows == 4000
    assert sum(reads) < PARSE_BLOCK_BYTES + (1 << 20)


@pytest.mark.parametrize("block", [BLOCK, None], ids=["blocks", "whole"])
def test_a_line_cut_by_binary_bytes_is_a_truncated_line(tmp_path: Path, block: int | None):
    text, _ = _stream_file(5, **dict.fromkeys(HAZARDS, False))
    path = tmp_path / "gyro.txt"
    path.write_bytes(text + b"1000000012345 0.12 -0." + bytes(1 << 20))
    parsed = parse_stream_text(path, (3,), 3, block_bytes=block or (2 << 20))
    assert parsed.rows == 4000 and parsed.dropped == {"truncated_line": 1}
    assert parsed.binary_at == len(text) + len(b"1000000012345 0.12 -0.")


@pytest.mark.parametrize("block", [BLOCK, None], ids=["blocks", "whole"])
def test_binary_bytes_with_text_after_them_are_one_line(tmp_path: Path, block: int | None):
    """Damage inside the file: stopping would lose the rows after it, so it is refused."""
    text, _ = _stream_file(6, **dict.fromkeys(HAZARDS, False))
    half = text.index(b"\n", len(text) // 2) + 1
    path = tmp_path / "acce.txt"
    path.write_bytes(text[:half] + bytes(200_000) + text[half:])
    with pytest.raises(IngestError) as err:
        parse_stream_text(path, (3,), 3, block_bytes=block or (2 << 20))
    line = err.value.one_line()
    assert str(path) in line and f"from byte {half}" in line and "text again after" in line
    assert "tr -d" in line


def test_text_in_another_script_is_not_binary(tmp_path: Path) -> None:
    """A comment in Chinese is all bytes above ASCII, and UTF-8: the file is read whole."""
    text, _ = _stream_file(7, n=500, **dict.fromkeys(HAZARDS, False))
    comment = "# 这是一个很长的中文注释行，用来说明这个文件里面的数据是加速度计在行走时记录的\n"
    path = tmp_path / "acce.txt"
    path.write_bytes(comment.encode() + text + comment.encode() * 3)
    assert len(comment.encode()) > 64
    parsed = parse_stream_text(path, (3,), 3)
    assert parsed.binary_at is None and parsed.rows == 500


@pytest.mark.parametrize(
    "encoding, comment",
    [
        ("latin-1", "# capteur " + "é" * 40),
        ("cp1251", "# датчик ускорения, запись при ходьбе по коридору второго этажа"),
        ("gbk", "# 这是一个很长的中文注释行，用来说明这个文件里面的数据是加速度计记录的"),
    ],
    ids=["latin-1", "cp1251", "gbk"],
)
def test_a_comment_in_another_encoding_is_not_binary(
    tmp_path: Path, encoding: str, comment: str
) -> None:
    """A comment line in Latin-1, CP1251 or GBK (no UTF-8, most bytes above ASCII) at the start
    and in the middle of the rows is a comment line, not binary bytes that end the text."""
    text, _ = _stream_file(8, n=500, **dict.fromkeys(HAZARDS, False))
    line = (comment + "\n").encode(encoding)
    half = text.index(b"\n", len(text) // 2) + 1
    path = tmp_path / "acce.txt"
    path.write_bytes(line + text[:half] + line + text[half:])
    alone = tmp_path / "alone.txt"
    alone.write_bytes(text)
    parsed = parse_stream_text(path, (3,), 3)
    assert parsed.binary_at is None and parsed.rows == 500
    want = parse_stream_text(alone, (3,), 3)
    want.comment_lines += 2
    _same(parsed, want)


def test_a_comment_in_another_encoding_across_a_read_is_not_binary(tmp_path: Path) -> None:
    """A Latin-1 comment line that a read of the file cuts in two is still a comment line."""
    text, _ = _stream_file(9, n=30_000, **dict.fromkeys(HAZARDS, False))
    line = ("# capteur " + "é" * 200 + "\n").encode("latin-1")
    cut = text.rindex(b"\n", 0, (1 << 20) - 100) + 1  # the line spans byte 1 MiB
    path = tmp_path / "acce.txt"
    path.write_bytes(text[:cut] + line + text[cut:])
    assert cut < 1 << 20 < cut + len(line)
    parsed = parse_stream_text(path, (3,), 3)
    assert parsed.binary_at is None and parsed.rows == 30_000 and parsed.comment_lines == 2
