"""Where a record's bad value is, said exactly: the file line (comments, blank lines, a BOM and
CRLF line ends counted as a text editor counts them), the column by name, the value as found."""

import re

import numpy as np
import pytest

import workbench as wb
from workbench.records import read_record


def _write(tmp_path, text, name="r.csv", encoding="utf-8", newline="\n"):
    path = tmp_path / name
    path.write_bytes(text.replace("\n", newline).encode(encoding))
    return path


def _rows(n=300, delim=","):
    t = np.arange(n) * 1e-3
    rng = np.random.default_rng(0)
    return [delim.join(f"{v:.6g}" for v in (t[k], *rng.standard_normal(4))) for k in range(n)]


@pytest.mark.parametrize("delim, newline, bom", [(",", "\n", False), (";", "\r\n", True),
                                                 ("\t", "\n", False), (" ", "\n", False)])
def test_bad_value_is_located_by_file_line_and_column_name(tmp_path, delim, newline, bom):
    rows = _rows(delim=delim)
    fields = rows[100].split(delim)
    fields[3] = "  abc"  if delim != " " else "abc"
    rows[100] = delim.join(fields)
    header = delim.join(["t", "u1", "u2", "y1", "y2"])
    text = ("\ufeff" if bom else "") + "\n".join([header, "# a comment", ""] + rows) + "\n"
    path = _write(tmp_path, text, newline=newline)
    # header line 1, comment line 2, blank line 3, rows from line 4: rows[100] is line 104
    with pytest.raises(wb.InputError, match=rf"^{path}: line 104, column 'y1': 'abc' is not a "
                                            rf"real number\.$"):
        read_record(path)


def test_long_bad_value_is_cut_at_40_characters_and_complex_values_named(tmp_path):
    rows = _rows()
    rows[5] = rows[5].replace(rows[5].split(",")[2], "x" * 60, 1)
    path = _write(tmp_path, "\n".join(["t,u1,u2,y1,y2"] + rows) + "\n")
    with pytest.raises(wb.InputError, match=rf"line 7, column 'u2': '{'x' * 40}' is not a real "
                                            rf"number\.$"):
        read_record(path)
    rows = _rows()
    rows[9] = ",".join(rows[9].split(",")[:1] + ["1+2j"] + rows[9].split(",")[2:])
    path = _write(tmp_path, "\n".join(["t,u1,u2,y1,y2"] + rows) + "\n", name="c.csv")
    with pytest.raises(wb.InputError, match=r"line 11, column 'u1': '1\+2j' is not a real number "
                                            r"\(complex values are not accepted\)\.$"):
        read_record(path)


def test_quoted_fields_are_values_not_errors(tmp_path):
    rows = _rows()
    rows[3] = ",".join(f'"{f}"' for f in rows[3].split(","))
    path = _write(tmp_path, "\n".join(['"t","u1","u2","y1","y2"'] + rows) + "\n")
    rec = read_record(path)
    assert rec.u.shape == (300, 2) and np.isfinite(rec.u).all()


def test_a_row_with_too_few_fields_is_named(tmp_path):
    rows = _rows()
    rows[20] = ",".join(rows[20].split(",")[:4])
    path = _write(tmp_path, "\n".join(["t,u1,u2,y1,y2", "# comment"] + rows) + "\n")
    with pytest.raises(wb.InputError, match=r"line 23 has 4 fields; the header names 5 columns"):
        read_record(path)


def test_explicit_columns_as_a_comma_string_or_a_list(tmp_path):
    rows = _rows()
    path = _write(tmp_path, "\n".join(["t,a,b,c,d"] + rows) + "\n")
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    for inputs, outputs in (("b, a", "d,c"), (["b", "a"], ["d", "c"])):
        rec = read_record(path, time="t", inputs=inputs, outputs=outputs)
        np.testing.assert_array_equal(rec.u, data[:, [2, 1]])
        np.testing.assert_array_equal(rec.y_acc, data[:, [4, 3]])
    for bad in ("", "a,,b", [], ["a", " "]):
        with pytest.raises(wb.InputError, match=r"^column names should be a non-empty list; "
                                                r"got "):
            read_record(path, time="t", inputs=bad, outputs="c,d")


@pytest.mark.parametrize("delim, gap", [(" ", "   "), (",", ", ")])
def test_bad_value_after_a_run_of_spaces_is_located(tmp_path, delim, gap):
    # Columns aligned with several spaces (or ", " after each comma): the spaces after a
    # delimiter start no field of their own, so the bad value is found, not a field count.
    rows = [gap.join(r.split(delim)) for r in _rows(delim=delim)]
    fields = rows[20].split(gap)
    fields[2] = '"abc"'
    rows[20] = gap.join(fields)
    header = gap.join(["t", "u1", "u2", "y1", "y2"])
    path = _write(tmp_path, "\n".join([header] + rows) + "\n")
    with pytest.raises(wb.InputError, match=rf"^{path}: line 22, column 'u2': 'abc' is not a "
                                            rf"real number\.$"):
        read_record(path)


def test_the_first_nul_byte_is_the_one_reported(tmp_path):
    # past the first 4 KiB (which the file-type sniffing reads), two NUL bytes: the first one
    # is named, by its offset in the file
    head = "t,u1,y1\n" + "".join(f"{k * 1e-3:.3f},1,2\n" for k in range(800))
    body = head.encode() + b"0.800,\x003,4\n0.801,5,\x00\n"
    path = tmp_path / "r.csv"
    path.write_bytes(body)
    first = body.index(b"\x00")
    assert first > 4096
    with pytest.raises(wb.InputError, match=rf"^{path}: NUL byte at offset {first}; a record is "
                                            r"UTF-8 text\.$"):
        read_record(path)


def test_a_drifting_clock_is_located_by_file_line(tmp_path):
    # Steps 0.5 % longer from row 150 on: no single step is off by the 2 % a jump needs, but
    # the time drifts from equal steps, most at the kink (row 150, file line 152).
    k = np.arange(300)
    t = 1e-3 * (k + 0.005 * np.maximum(k - 150, 0))
    rng = np.random.default_rng(0)
    rows = [f"{t[i]:.9g},{rng.standard_normal():.6g},{rng.standard_normal():.6g}"
            for i in range(300)]
    path = _write(tmp_path, "\n".join(["t,u1,y1"] + rows) + "\n")
    with pytest.raises(wb.InputError, match=rf"^{path}: the time column 't' should increase in "
                                            r"equal steps; at line 152 it is "):
        read_record(path)


def test_a_quoted_column_name_after_a_space_keeps_its_delimiter():
    # "t, u1, "y1, m/s²"": the space after the comma does not stop the quote from being one
    from workbench import records

    index, delim, names = records._header("r.csv", ['# a comment', 't, u1, "y1, m/s²", y2'])
    assert (index, delim) == (1, ",") and names == ["t", "u1", "y1, m/s²", "y2"]


@pytest.mark.parametrize("lines, col, expected", [
    (["0,1", "1,2"], 0, 0.5),            # whole seconds: rounded to ±0.5
    (["0.000021,1", "0.5,2"], 0, 5e-7),   # the most decimals printed
    (["0,1"], 3, 0.0),                   # no such column in the lines: unknown
    (["1e-3,1"], 0, 0.0),                # exponent notation: its own significant digits
])
def test_printed_resolution_of_the_time_column(lines, col, expected):
    from workbench import records

    assert records._printed_resolution(lines, ",", col) == pytest.approx(expected, rel=1e-12)


def test_an_indented_comment_among_the_rows_is_skipped_when_locating_a_bad_value(tmp_path):
    rows = _rows()
    # (csv's skipinitialspace already drops the spaces before a first field, not a tab)
    rows.insert(50, "\t # an indented note in the data")
    fields = rows[120].split(",")
    fields[1] = "n/a"
    rows[120] = ",".join(fields)
    path = _write(tmp_path, "\n".join(["t,u1,u2,y1,y2"] + rows) + "\n")
    # header line 1, rows from line 2: rows[120] is line 122 (the note is line 52)
    with pytest.raises(wb.InputError, match=rf"^{path}: line 122, column 'u1': 'n/a' is not a "
                                            rf"real number\.$"):
        read_record(path)


@pytest.mark.parametrize("header, empty", [("t,,y1", "[2]"), (",u1,y1", "[1]"),
                                           ("t,u1,,y1,", "[3, 5]")])
def test_unnamed_header_columns_are_named_by_their_position_from_one(tmp_path, header, empty):
    path = tmp_path / "r.csv"
    width = header.count(",") + 1
    path.write_text(header + "\n" + "\n".join(",".join(["0.001"] * width) for _ in range(5))
                    + "\n")
    with pytest.raises(wb.InputError, match=rf"^{path}: header column\(s\) "
                                            rf"{re.escape(empty)} have no name\.$"):
        read_record(path)


@pytest.mark.parametrize("header, role, number, first, second", [
    ("t,u1,u2,y1,y01", "acceleration", 1, "y1", "y01"),
    ("t,u02,u2,y1,y2", "force", 2, "u02", "u2"),
])
def test_two_columns_of_one_channel_are_refused_by_name(tmp_path, header, role, number,
                                                        first, second):
    # Channel numbers are read as integers: y1 and y01 are both accelerometer 1, and the record
    # cannot say which one is meant.
    path = _write(tmp_path, "\n".join([header] + _rows()) + "\n")
    with pytest.raises(wb.InputError, match=rf"^{path}: two {role} columns are channel {number} "
                                            rf"\('{first}' and '{second}'\)\.$"):
        read_record(path)


@pytest.mark.parametrize("ts, message", [
    (-1.0, "ts should be finite and > 0; got -1.0."),
    (0, "ts should be finite and > 0; got 0."),
    ("1 ms", "ts should be a real number; got str."),
])
def test_a_bad_sampling_time_argument_is_named_before_the_file_is_read(tmp_path, ts, message):
    path = _write(tmp_path, "\n".join(["t,u1,u2,y1,y2"] + _rows()) + "\n")
    with pytest.raises(wb.InputError) as err:
        read_record(path, ts=ts)
    assert str(err.value) == message


def test_two_samples_make_a_record_and_one_does_not(tmp_path):
    # Two samples give a time step (whether they are enough to identify is for identification
    # to say); one sample is refused by name.
    rec = read_record(_write(tmp_path, "t,u1,y1\n0,1,2\n0.001,3,4\n"))
    assert rec.ts == 0.001 and rec.u.shape == (2, 1) and rec.y_acc.tolist() == [[2.0], [4.0]]
    path = _write(tmp_path, "t,u1,y1\n0,1,2\n", name="one.csv")
    with pytest.raises(wb.InputError) as err:
        read_record(path)
    assert str(err.value) == f"{path}: one sample; a record needs at least two."
