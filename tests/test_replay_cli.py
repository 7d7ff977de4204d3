"""``legswing replay`` end to end: files, errors, byte-identical outputs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from legswing.host.cli.main import main

PATHOLOGICAL_INPUT = """t_us,theta,omega,fresh
0,0.0,0.0,1
1000,nan,0.0,1
2000,0.1,inf,1
3000,-inf,1e300,0
3000,0.2,-1e300,1
2500,0.3,2.0,1
4000,1e-320,-0.0,1
"""


def _replay(tmp_path: Path, text: str, impl: str) -> bytes:
    src = tmp_path / "in.csv"
    src.write_text(text)
    n = len(list(tmp_path.glob("out-*.csv")))
    out = tmp_path / f"out-{impl}-{n}.csv"  # --out is a new file: never overwritten
    assert main(["replay", str(src), "--impl", impl, "--out", str(out)]) == 0
    return out.read_bytes()


@pytest.mark.parametrize("text", [PATHOLOGICAL_INPUT])
def test_pathological_inputs_give_identical_files(tmp_path: Path, text: str) -> None:
    # reference implementation, exact: the two files must be equal byte for byte
    assert _replay(tmp_path, text, "native") == _replay(tmp_path, text, "python")


@pytest.mark.parametrize(("text", "message"), [
    ("", "is empty; expected a CSV with the header t_us,theta,omega[,fresh]"),
    ("t_us,theta,omega\n", "has no data rows; expected a CSV with the header"),
    ("\x00\x01binary\xff", "is not a text CSV (binary data at byte 0)"),
])
def test_empty_or_binary_input_exits_2_and_leaves_no_output(tmp_path: Path, text: str,
                                                             message: str, capsys) -> None:
    src = tmp_path / "in.csv"
    src.write_bytes(text.encode("latin-1"))
    out = tmp_path / "out.csv"
    assert main(["replay", str(src), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and not out.exists()


def test_out_is_checked_before_computing_and_never_overwritten(tmp_path: Path, capsys) -> None:
    src = tmp_path / "in.csv"
    src.write_text("t_us,theta,omega\n0,0.1,1.0\n")
    existing = tmp_path / "existing.csv"
    existing.write_text("keep me\n")
    assert main(["replay", str(src), "--out", str(existing)]) == 2
    assert "exists; it is never overwritten" in capsys.readouterr().err
    assert existing.read_text() == "keep me\n"
    assert main(["replay", str(src), "--out", str(tmp_path)]) == 2
    assert "is a folder; --out takes the name of a new file" in capsys.readouterr().err
    deep = tmp_path / "missing" / "deeper" / "o.csv"
    assert main(["replay", str(src), "--out", str(deep)]) == 0 and deep.exists()


def test_fresh_column_is_optional(tmp_path: Path) -> None:
    a = _replay(tmp_path, "t_us,theta,omega\n0,0.1,1.0\n1000,0.2,1.0\n", "python")
    b = _replay(tmp_path, "t_us,theta,omega,fresh\n0,0.1,1.0,1\n1000,0.2,1.0,1\n", "python")
    assert a == b


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("t_us,theta\n0,1\n", "missing column(s) omega"),
        ("t_us,theta,omega\n0,abc,1\n", "line 2 theta: 'abc' is not a number"),
        ("t_us,theta,omega\n1.5,0,1\n", "line 2 t_us: '1.5' is not an integer"),
        ("t_us,theta,omega\n-1,0,1\n", "outside 0 .. 2^63-1"),
        ("t_us,theta,omega,fresh\n0,0,1,2\n", "fresh: 2 is not 0 or 1"),
        ("t_us,theta,omega\n0,0\n", "2 fields, header has 3"),
    ],
)
def test_malformed_input_is_one_line_error(tmp_path: Path, text: str, message: str) -> None:
    src = tmp_path / "bad.csv"
    src.write_text(text)
    result = subprocess.run(
        [sys.executable, "-m", "legswing", "replay", str(src), "--out", str(tmp_path / "o.csv")],
        capture_output=True, text=True, check=False,
    )
    assert result.returncode == 2
    assert message in result.stderr
    assert "Traceback" not in result.stderr and result.stderr.count("\n") == 1


def test_bad_parameter_file_is_rejected(tmp_path: Path) -> None:
    src = tmp_path / "in.csv"
    src.write_text("t_us,theta,omega\n0,0,0\n")
    params = tmp_path / "p.json"
    params.write_text('{"lambda_a": 2.5}')
    code = main(["replay", str(src), "--out", str(tmp_path / "o.csv"), "--params", str(params)])
    assert code == 2
    params.write_text('{"no_such": 1}')
    assert main(["replay", str(src), "--out", str(tmp_path / "o.csv"), "--params", str(params)]) == 2


def test_summary_is_printed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    repo = Path(__file__).resolve().parents[1]
    assert main(["replay", str(repo / "examples" / "swing.csv"), "--out", str(tmp_path / "o.csv")]) == 0
    text = capsys.readouterr().out
    assert "ticks: 17301" in text and "adaptations: 8" in text
    # closed loop (examples/README.md): it ends where the twin run it came from ended
    last = float(text.split("last event error: ")[1].split(" %")[0])
    assert abs(last) < 5.0
