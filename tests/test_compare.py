"""Measured-data comparison: file validation, resampling, and the differences reported."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dlcc.analysis.compare import compare_logs, load_joint_log
from dlcc.cli import main
from dlcc.errors import InputError

HEADER = "t_s,q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad"


def write(path, lines):
    path.write_text("\n".join(lines) + "\n")
    return path


def test_reads_documented_header_in_any_column_order_with_extra_columns(tmp_path):
    path = write(tmp_path / "m.csv", [
        "q6_rad,extra,t_s,q1_rad,q2_rad,q3_rad,q4_rad,q5_rad",
        "6,99,0.0,1,2,3,4,5",
        "16,99,0.5,11,12,13,14,15",
    ])
    log = load_joint_log(path)
    np.testing.assert_array_equal(log.t, [0.0, 0.5])
    np.testing.assert_array_equal(log.q, [[1, 2, 3, 4, 5, 6], [11, 12, 13, 14, 15, 16]])


@pytest.mark.parametrize(
    ("lines", "where"),
    [
        (["t_s,q1_rad,q2_rad,q3_rad,q4_rad,q5_rad", "0,0,0,0,0,0"], "q6_rad"),
        ([HEADER, "0,0,0,0,0,0,0", "0.1,0,abc,0,0,0,0"], "line 3, column q2_rad"),
        ([HEADER, "0,0,0,0,0,0,0", "0.1,0,nan,0,0,0,0"], "line 3, column q2_rad"),
        ([HEADER, "0,0,0,0,0,0,0", "0.2,0,0,0,0,0,0", "0.1,0,0,0,0,0,0"], "line 4, column t_s"),
        ([HEADER, "0,0,0,0,0,0,0", "0,0,0,0,0,0,0"], "line 3, column t_s"),
        ([HEADER, "0,0,0,0,0,0,0", "0.1,0,0,0"], "line 3"),
        ([HEADER, "0,0,0,0,0,0,0"], "rows"),
        ([""], "line 1"),
    ],
    ids=["missing-column", "non-numeric", "nan", "time-decreasing", "time-repeated",
         "short-row", "one-row", "empty"],
)
def test_malformed_measured_file_is_rejected_with_line_and_column(tmp_path, lines, where):
    path = write(tmp_path / "bad.csv", lines)
    with pytest.raises(InputError) as caught:
        load_joint_log(path)
    assert where in str(caught.value)
    assert str(path) in str(caught.value)


def test_identical_logs_compare_to_zero_and_offsets_show_up(seed6r):
    t = np.linspace(0.0, 1.0, 101)
    q = np.column_stack([0.3 * np.sin(t + j) for j in range(6)])
    simulated = load_like(t, q)
    same = compare_logs(seed6r, simulated, load_like(t, q))
    assert same.summary["cartesian_difference_m"]["max"] == 0.0
    offset = np.zeros(6)
    offset[1] = 1e-3
    shifted = compare_logs(seed6r, simulated, load_like(t, q + offset))
    joint = shifted.summary["joint_difference_rad"]
    np.testing.assert_allclose(joint["max"], offset, atol=1e-15)
    np.testing.assert_allclose(joint["rms"], offset, atol=1e-15)
    # A 1 mrad shoulder offset moves the tool by about lever arm x 1 mrad (0.5-1.3 m here).
    assert 0.3e-3 < shifted.summary["cartesian_difference_m"]["max"] < 1.5e-3


def test_measured_samples_are_linearly_resampled_onto_the_simulated_times(seed6r):
    t_sim = np.linspace(0.0, 1.0, 11)
    q_sim = np.outer(t_sim, np.arange(1, 7) * 0.1)
    t_meas = np.linspace(0.0, 1.0, 4)  # coarser, same linear motion: interpolation is exact
    q_meas = np.outer(t_meas, np.arange(1, 7) * 0.1)
    result = compare_logs(seed6r, load_like(t_sim, q_sim), load_like(t_meas, q_meas))
    np.testing.assert_allclose(result.q_measured, q_sim, atol=1e-15)


def test_no_overlap_in_time_is_an_input_error(seed6r):
    q = np.zeros((3, 6))
    with pytest.raises(InputError, match="overlap"):
        compare_logs(seed6r, load_like(np.array([0.0, 1.0, 2.0]), q),
                     load_like(np.array([5.0, 6.0, 7.0]), q))


def load_like(t, q):
    from dlcc.analysis.compare import JointLog

    return JointLog(t=np.asarray(t, float), q=np.asarray(q, float))


@pytest.mark.slow
def test_cli_compare_writes_json_and_figures_and_rejects_bad_file(tmp_path, capsys):
    run_dir = tmp_path / "run"
    assert main(["simulate", "paper-ptp", "--out", str(run_dir)]) == 0
    # The run's own time series is a valid measured file: it must compare to zero difference.
    assert main(["compare", str(run_dir), str(run_dir / "timeseries.csv"),
                 "--out", str(tmp_path / "cmp")]) == 0
    summary = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    assert summary["cartesian_difference_m"]["max"] < 1e-9
    assert summary["samples"] == 4501
    for name in ("compare_joint_angles.png", "compare_path_3d.png"):
        assert (tmp_path / "cmp" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad = write(tmp_path / "bad.csv", [HEADER, "0,0,0,0,0,0,0", "0.1,0,x,0,0,0,0"])
    capsys.readouterr()
    assert main(["compare", str(run_dir), str(bad)]) == 2
    err = capsys.readouterr().err
    assert "line 3" in err and "q2_rad" in err and "Traceback" not in err


@pytest.mark.slow
def test_summary_and_cli_say_what_was_compared(tmp_path, capsys):
    """A shorter log is compared on the overlap only, and "final" is at the overlap's end."""
    run_dir = tmp_path / "run"
    assert main(["simulate", "paper-ptp", "--set", "until_s=0.5", "--out", str(run_dir)]) == 0
    rows = (run_dir / "timeseries.csv").read_text().splitlines()
    header = rows[0].split(",")
    keep = [header.index(c) for c in ("t_s", *(f"q{j}_rad" for j in range(1, 7)))]
    short = [",".join(header[i] for i in keep)]
    short += [",".join(row.split(",")[i] for i in keep) for row in rows[1:401]]  # 0-0.399 s
    measured = write(tmp_path / "short.csv", short)
    capsys.readouterr()
    assert main(["compare", str(run_dir), str(measured), "--out", str(tmp_path / "c")]) == 0
    printed = capsys.readouterr().out
    summary = json.loads((tmp_path / "c" / "compare.json").read_text())
    assert summary["overlap_s"] == [0.0, pytest.approx(0.399)]
    assert summary["simulated_span_s"] == [0.0, pytest.approx(0.5)]
    assert summary["measured_span_s"] == [0.0, pytest.approx(0.399)]
    assert summary["samples"] == 400
    assert "t = 0 to 0.399 s, 400 samples" in printed
    assert "simulated 0 to 0.5 s, measured 0 to 0.399 s" in printed
    assert '"final" is at t = 0.399 s' in printed
@pytest.mark.parametrize("cell", ["1_0", "\xa01", "1\u2009", "\u0661", "\u0661\u0662", "0x1",
                                  "infinity", "1e400"])
def test_cells_must_be_plain_ascii_decimals(tmp_path, cell):
    path = write(tmp_path / "m.csv", [HEADER, "0,0,0,0,0,0,0", f"0.1,0,{cell},0,0,0,0"])
    with pytest.raises(InputError) as caught:
        load_joint_log(path)
    assert caught.value.field == "line 3, column q2_rad" and caught.value.value == cell
    assert caught.value.source == str(path)


def test_oversized_field_and_invalid_utf8_are_refused(tmp_path):
    path = write(tmp_path / "m.csv", [HEADER, "0,0,0,0,0,0,0", "0.1,0," + "1" * 200_000
                                      + ",0,0,0,0"])
    with pytest.raises(InputError) as caught:
        load_joint_log(path)
    assert caught.value.field == "line 3" and "not valid CSV" in caught.value.rule
    path.write_bytes(f"{HEADER}\n0,0,0,0,0,0,0\n0.1,\xff,0,0,0,0,0\n".encode("latin-1"))
    with pytest.raises(InputError, match="UTF-8") as caught:
        load_joint_log(path)
    assert caught.value.field == "line 3"


def fake_run(folder, summary: dict, complete: bool = True):
    """A run folder as dlcc simulate leaves it: summary.json, timeseries.csv, manifest."""
    from dlcc.io.output import MANIFEST

    folder.mkdir()
    (folder / "summary.json").write_text(json.dumps(summary))
    write(folder / "timeseries.csv", [HEADER, "0,0,0,0,0,0,0", "1,0.1,0,0,0,0,0"])
    if complete:
        (folder / MANIFEST).write_text('{"complete": true}\n')
    return folder


@pytest.mark.parametrize(("summary", "field"), [
    ({"robot": 5, "payload_kg": 0.0}, "robot"),
    ({"robot": "seed6r", "payload_kg": "1"}, "payload_kg"),
    ({"robot": "seed6r", "payload_kg": -1.0}, "payload_kg"),
    ({"robot": "seed6r", "payload_kg": True}, "payload_kg"),
    ({"robot": "seed6r", "payload_kg": 0.0, "goal_position_m": ["a", 0, 0]},
     "goal_position_m"),
    ({"payload_kg": 0.0}, "robot"),
    ([1, 2], "<root>"),
])
def test_run_summary_types_are_checked_naming_summary_json(tmp_path, summary, field):
    from dlcc.analysis.compare import compare_run

    run = fake_run(tmp_path / "run", summary)
    with pytest.raises(InputError) as caught:
        compare_run(run, run / "timeseries.csv")
    assert caught.value.source == str(run / "summary.json") and caught.value.field == field


def test_incomplete_run_folder_is_refused(tmp_path):
    from dlcc.analysis.compare import compare_run

    run = fake_run(tmp_path / "run", {"robot": "seed6r", "payload_kg": 0.0}, complete=False)
    with pytest.raises(InputError, match="not a complete dlcc run folder"):
        compare_run(run, run / "timeseries.csv")
    good = fake_run(tmp_path / "good", {"robot": "seed6r", "payload_kg": 0.0})
    assert compare_run(good, good / "timeseries.csv").summary["samples"] == 2


def test_cli_compare_with_a_device_exits_2(tmp_path, capsys):
    run = fake_run(tmp_path / "run", {"robot": "seed6r", "payload_kg": 0.0})
    assert main(["compare", str(run), "/dev/zero", "--out", str(tmp_path / "cmp")]) == 2
    err = capsys.readouterr().err
    assert "/dev/zero" in err and "not a regular file" in err and "Traceback" not in err


def test_absurd_payload_in_a_run_summary_is_blamed_on_summary_json(tmp_path):
    from dlcc.analysis.compare import compare_run

    run = fake_run(tmp_path / "run", {"robot": "seed6r", "payload_kg": 1e200})
    with pytest.raises(InputError) as caught:
        compare_run(run, run / "timeseries.csv")
    assert caught.value.source == str(run / "summary.json")
    assert caught.value.field == "payload_kg" and "with this payload" in caught.value.rule
