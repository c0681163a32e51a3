"""The fast and the robust parsing paths agree; the junk-row filter agrees with plain Python."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
from hypothesis import given, settings
from hypothesis import strategies as st

from collector.textparse import _fast, _keep_width, _robust, parse_stream_text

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


def test_commas_tabs_and_padding_are_understood(tmp_path: Path) -> None:
    for sep in [",", "\t", "  "]:
        path = tmp_path / "f.txt"
        path.write_text(f"# h\n10{sep}1{sep}2{sep}3\n20{sep}4{sep}5{sep}6 \n")
        parsed = parse_stream_text(path, (3,), 3)
        np.testing.assert_array_equal(parsed.t_int, [10, 20])
        np.testing.assert_array_equal(parsed.values, [[1, 2, 3], [4, 5, 6]])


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
