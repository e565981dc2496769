"""Loading and validating points tables: formats, column spellings, and precise errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from axiscal.evaluation import InputError, as_points, evaluate, load_points
from axiscal.evaluation import points as points_mod

HEADER = "target_mm,run,direction,actual_mm\n"


def write(tmp_path: Path, text: str, name: str = "p.csv") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_direction_words_any_case(tmp_path: Path) -> None:
    words_up = ["up", "UP", "+", "Forward", " forward "]
    words_down = ["down", "Down", "-", "BACKWARD", "backward"]
    lines = [f"10,{i},{w},10.001" for i, w in enumerate(words_up)] + [f"10,{i},{w},10.002" for i, w in
                                                                        enumerate(words_down)]
    pts = load_points(write(tmp_path, HEADER + "\n".join(lines) + "\n"))
    assert pts.up.tolist() == [True] * 5 + [False] * 5
    np.testing.assert_allclose(pts.deviation_um, [1.0] * 5 + [2.0] * 5, atol=1e-9)


def test_deviation_column_and_extra_columns_ignored(tmp_path: Path) -> None:
    text = "Target_MM;Run;Direction;Deviation_um;comment\n0;1;up;1.5;x\n0;2;up;2.5;y\n"
    pts = load_points(write(tmp_path, text))
    assert pts.deviation_um.tolist() == [1.5, 2.5]
    assert evaluate(pts).metrics["E_up"] == 0.0


def test_deviation_wins_over_actual(tmp_path: Path) -> None:
    text = "target_mm,run,direction,actual_mm,deviation_um\n5,1,up,5.5,3\n5,2,up,5.5,4\n"
    assert load_points(write(tmp_path, text)).deviation_um.tolist() == [3.0, 4.0]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("target_mm,direction,actual_mm\n1,up,1\n", r"missing column 'run'"),
        ("target_mm,run,direction\n1,1,up\n", r"missing column 'actual_mm' or 'deviation_um'"),
        (HEADER + "1,1,up,1\n1,2,sideways,1\n", r"line 3, column 'direction': unknown direction 'sideways'"),
        (HEADER + "1,1,up,1\n1,2,,1\n", r"line 3, column 'direction': unknown direction empty"),
        (HEADER + "1,1,up,1\n1,2,up,nan\n", r"line 3, column 'actual_mm': NaN"),
        (HEADER + "1,1,up,1\nabc,2,up,1\n", r"line 3, column 'target_mm': not a number \('abc'\)"),
        (HEADER + "1,1,up,1\n1,,up,1\n", r"line 3, column 'run': empty"),
        (HEADER + "1,1,up,1\n1,1.5,up,1\n", r"line 3, column 'run': run 1.5 is not a whole number"),
        (HEADER + "1,1,up,1\n1,1,up,2\n", r"line 3: duplicates line 2 \(target 1 mm, run 1, up\)"),
        (HEADER + "1,1,up,1\n1,2,up\n", r"line 3: 3 fields, the header has 4"),
        (HEADER, r"no data rows"),
        ("", r"file is empty"),
        (HEADER + "1,1,up,inf\n1,2,up,1\n", r"line 2, column 'actual_mm': inf is not a finite number"),
    ],
)
def test_bad_csv_says_what_and_where(tmp_path: Path, text: str, message: str) -> None:
    p = write(tmp_path, text)
    with pytest.raises(InputError, match=message) as info:
        load_points(p)
    assert str(info.value).startswith(str(p))
    assert "\n" not in str(info.value)


def test_unreadable_files(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        load_points(tmp_path / "missing.csv")
    with pytest.raises(InputError, match="is a directory"):
        load_points(tmp_path)
    bad = tmp_path / "x.parquet"
    bad.write_bytes(b"PAR1 not really")
    with pytest.raises(InputError, match="not a readable Parquet file"):
        load_points(bad)
    binary = tmp_path / "b.csv"
    binary.write_bytes(b"\xff\xfe\x00\x81\x82")
    with pytest.raises(InputError, match="not a text"):
        load_points(binary)


def test_parquet_and_dataframes_agree(tmp_path: Path) -> None:
    import polars as pl

    rows = [dict(target_mm=float(t), run=r, direction=d, deviation_um=float(t * r % 7) + (d == "down"))
            for t in (3, 9, 12) for r in (1, 2, 3) for d in ("up", "down")]
    df = pl.DataFrame(rows)
    path = tmp_path / "p.parquet"
    df.write_parquet(path)
    a = evaluate(df).metrics
    assert evaluate(path).metrics == a
    assert evaluate(df.to_arrow()).metrics == a
    assert evaluate({k: df[k].to_list() for k in df.columns}).metrics == a
    assert evaluate(rows).metrics == a


def test_parquet_error_names_row(tmp_path: Path) -> None:
    import polars as pl

    path = tmp_path / "p.parquet"
    pl.DataFrame({"target_mm": [1.0, 1.0], "run": [1, 2], "direction": ["up", "north"],
                  "deviation_um": [1.0, 2.0]}).write_parquet(path)
    with pytest.raises(InputError, match=r"row 2, column 'direction': unknown direction 'north'"):
        load_points(path)


def test_big_csv_path_gives_same_points_and_errors(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    text = HEADER + "".join(f"{t},{r},{d},{t + 0.001 * r}\n" for t in (1, 2) for r in (1, 2, 3) for d in ("up", "down"))
    p = write(tmp_path, text)
    small = load_points(p)
    monkeypatch.setattr(points_mod, "BIG_CSV_BYTES", 10)
    big = load_points(p)
    for name in ("target_mm", "run", "up", "deviation_um"):
        np.testing.assert_array_equal(getattr(small, name), getattr(big, name))
    bad = write(tmp_path, text + "2,4,up,oops\n", "bad.csv")
    with pytest.raises(InputError, match=r"line 14, column 'actual_mm': not a number \('oops'\)"):
        load_points(bad)


def test_targets_grouped_despite_float_noise() -> None:
    pts = as_points({"target_mm": [27.0, 27.000000000001, 27.0, 26.999999999999], "run": [1, 2, 1, 2],
                     "direction": ["up", "up", "down", "down"], "deviation_um": [1.0, 2.0, 3.0, 4.0]})
    assert evaluate(pts).positions.n_targets == 1


def test_optional_columns_aliases(tmp_path: Path) -> None:
    text = "target_mm,run,direction,deviation_um,temperature_c,ch1,Pressure_Pa\n1,1,up,1,20.5,0.1,\n1,2,up,2,20.7,0.2,98000\n"
    pts = load_points(write(tmp_path, text))
    assert pts.extra["air_temp_c"].tolist() == [20.5, 20.7]
    assert pts.extra["ch1_mm"].tolist() == [0.1, 0.2]
    assert np.isnan(pts.extra["pressure_pa"][0]) and pts.extra["pressure_pa"][1] == 98000


def test_points_from_captured_schema_records() -> None:
    from axiscal.evaluation.points import points_from_captured
    from axiscal.schemas import CapturedPoint, ChannelStats, EnvReading

    def cp(seq, t, run, d, dev):
        chans = [ChannelStats(mean_mm=t + dev / 1000 + k * 1e-4, std_um=0.01, min_mm=t, max_mm=t, n=10)
                 for k in range(3)]
        env = EnvReading(time=0.0, air_temp_c=[20.1, 20.3], pressure_pa=98600.0, humidity_pct=40.0,
                         wavelength_nm=632.99, material_temp_c=[])
        return CapturedPoint(seq=seq, target_index=0, target_mm=t, run=run, direction=d, actual_mm=t + dev / 1000,
                             deviation_um=dev, channels=chans, feedback_mm=t, env=env, t_move_start=0.0,
                             t_in_position=1.0, t_capture=2.0 + seq, pitch_urad=5.0)

    caps = [cp(0, 10.0, 1, "up", 1.0), cp(1, 10.0, 1, "down", 3.0), cp(2, 10.0, 2, "up", 2.0),
            cp(3, 10.0, 2, "down", 4.0)]
    pts = points_from_captured(caps)
    assert pts.up.tolist() == [True, False, True, False]
    assert evaluate(pts).metrics["B_mean"] == pytest.approx(-2.0)
    assert pts.extra["air_temp_c"][0] == pytest.approx(20.2)
    assert "material_temp_c" not in pts.extra and "yaw_urad" not in pts.extra
    assert pts.extra["ch2_mm"][0] == pytest.approx(10.0011)
