"""LIGGGHTS dump reader: round trip, both layouts, column selection, truncated/malformed snapshots."""
import numpy as np
import pytest

from workflow_scripts.dem.dump import (
    CONTRACT_COLUMNS,
    DumpFormatError,
    iter_snapshots,
    read_dump,
    snapshot_steps,
    write_dump,
)

BOX = np.array([[-0.03, 0.03], [-0.03, 0.03], [0.145, 0.155]])


def columns(n, seed):
    rng = np.random.default_rng(seed)
    cols = {"id": np.arange(1, n + 1), "type": np.ones(n, int)}
    for c in ("x", "y", "z", "vx", "vy", "vz"):
        cols[c] = rng.uniform(-0.03, 0.03, n)
    cols["radius"] = rng.uniform(8.1e-4, 9.9e-4, n)
    cols["mass"] = 1560 * 4 / 3 * np.pi * cols["radius"] ** 3
    return cols


def test_round_trip_multi_snapshot_file(tmp_path):
    snaps = [(1000 * k, BOX, columns(50 + k, k)) for k in range(4)]
    path = write_dump(tmp_path / "slab.dump", snaps)
    got = read_dump(path, ["x", "vz", "mass", "id"])
    assert [s.step for s in got] == [0, 1000, 2000, 3000]
    for (step, _, cols), s in zip(snaps, got):
        assert set(s.columns) == {"x", "vz", "mass", "id"}          # only the requested columns kept
        # written with %.10g: relative round-trip error <= 5e-10
        np.testing.assert_allclose(s["x"], cols["x"], rtol=1e-9)
        np.testing.assert_allclose(s["mass"], cols["mass"], rtol=1e-9)
        assert s["id"].dtype == np.int64 and np.array_equal(s["id"], cols["id"])
    np.testing.assert_allclose(got[0].box, BOX)
    picked = read_dump(path, ["x"], steps=[1000, 3000])
    assert [s.step for s in picked] == [1000, 3000]
    np.testing.assert_allclose(picked[1]["x"], snaps[3][2]["x"], rtol=1e-9)
    assert [s.step for s in iter_snapshots(path, ["x"], steps=[2000])] == [2000]


def test_directory_of_per_snapshot_files_in_step_order(tmp_path):
    for step in (30, 10, 20, 200):   # zero-padded names as `dump_modify pad 10` writes them
        write_dump(tmp_path / f"slab.{step:010d}.dump", [(step, BOX, columns(5, step))])
    assert snapshot_steps(tmp_path).tolist() == [10, 20, 30, 200]
    got = list(iter_snapshots(tmp_path, CONTRACT_COLUMNS, steps=[20, 200]))
    assert [s.step for s in got] == [20, 200]
    assert got[0].positions().shape == (5, 3)


def test_empty_snapshot(tmp_path):
    path = write_dump(tmp_path / "e.dump", [(5, BOX, {c: np.empty(0) for c in CONTRACT_COLUMNS})])
    (s,) = read_dump(path)
    assert s.n_atoms == 0


def write_text(tmp_path, text):
    p = tmp_path / "bad.dump"
    p.write_text(text)
    return p


def good_text(n=3, steps=(0, 10)):
    from workflow_scripts.dem.dump import format_snapshot
    return "".join(format_snapshot(s, BOX, columns(n, s)) for s in steps)


def test_truncated_snapshot_names_file_and_line(tmp_path):
    text = good_text(3, (0, 10))
    lines = text.splitlines()
    p = write_text(tmp_path, "\n".join(lines[:-1]) + "\n")         # last atom line of step 10 lost
    with pytest.raises(DumpFormatError) as e:
        read_dump(p)
    # second snapshot starts at line 13 (9 header + 3 atoms); its data start at line 22
    assert f"{p}:22" in str(e.value) and "truncated" in str(e.value) and "step 10" in str(e.value)


def test_truncated_header(tmp_path):
    text = good_text(3, (0,)) + "ITEM: TIMESTEP\n10\nITEM: NUMBER OF ATOMS\n"
    with pytest.raises(DumpFormatError, match=r"bad.dump:13: snapshot header is truncated"):
        read_dump(write_text(tmp_path, text))


def test_malformed_value_names_line(tmp_path):
    lines = good_text(3, (0, 10)).splitlines()
    lines[22] = lines[22].replace(lines[22].split()[4], "1.2.3", 1)  # atom 2 of the second snapshot
    with pytest.raises(DumpFormatError, match=r"bad.dump:23: non-numeric value"):
        read_dump(write_text(tmp_path, "\n".join(lines) + "\n"))


def test_missing_value_names_line(tmp_path):
    lines = good_text(3, (0,)).splitlines()
    lines[10] = " ".join(lines[10].split()[:-1])
    with pytest.raises(DumpFormatError, match=r"bad.dump:11: 9 values, expected 10"):
        read_dump(write_text(tmp_path, "\n".join(lines) + "\n"))


def test_nan_and_missing_column_and_garbage(tmp_path):
    lines = good_text(3, (0,)).splitlines()
    lines[9] = lines[9].replace(lines[9].split()[3], "nan", 1)
    with pytest.raises(DumpFormatError, match=r"bad.dump:10: non-finite"):
        read_dump(write_text(tmp_path, "\n".join(lines) + "\n"))
    with pytest.raises(DumpFormatError, match=r"columns \['omegax'\] missing"):
        read_dump(write_text(tmp_path, good_text()), ["x", "omegax"])
    with pytest.raises(DumpFormatError, match="not a LIGGGHTS dump"):
        read_dump(write_text(tmp_path, "hello\n"))
