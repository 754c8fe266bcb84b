"""Steady-state detection (Eq. 9) on synthetic throughput signals with a known settling time."""
import numpy as np
import pandas as pd
import pytest

from workflow_scripts.bridge.throughput import (
    SteadyStateError,
    analyse,
    centred_mean,
    first_steady_index,
    next_period_start,
    throughput_table,
)

PERIOD = 1.25      # s, T_S at 48 rpm
DT = 0.01          # s, output interval
STATIONS = {"z0": 0.12, "z1": 0.15, "z2": 0.165, "z3": 0.1875, "z4": 0.21}


def synthetic_throughput(ramp_end, t_end=20.0, noise=0.05, seed=1):
    """Per-interval volume: linear ramp from 0 to V_s until ``ramp_end``, then steady, times a
    once-per-turn pulse (the screw delivers in one pulse per turn, docs/method.md §10) and 5 % noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(1, int(round(t_end / DT)) + 1) * DT
    rows = []
    for k, (name, z) in enumerate(STATIONS.items()):
        v_s = 2e-8 * (1 + 0.1 * k)
        level = v_s * np.clip(t / ramp_end, 0, 1)
        pulse = 1 + 0.6 * np.cos(2 * np.pi * t / PERIOD + k)
        v = level * pulse * (1 + noise * rng.standard_normal(t.size))
        rows.append(pd.DataFrame({"time": t, "station": name, "z": z, "volume": v,
                                  "count": 0, "mean_vz": 0.0}))
    return pd.concat(rows, ignore_index=True)


def test_centred_mean_matches_direct_loop():
    x = np.random.default_rng(0).standard_normal((50, 2))
    got = centred_mean(x, 7)
    want = np.array([x[k - 3:k + 4].mean(axis=0) for k in range(3, 47)])
    assert np.all(np.isnan(got[:3])) and np.all(np.isnan(got[47:]))
    np.testing.assert_allclose(got[3:47], want, rtol=0, atol=1e-14)   # cumsum round-off only
    even = centred_mean(x, 4)                                        # rows k-1 … k+2
    np.testing.assert_allclose(even[1], x[0:4].mean(axis=0), atol=1e-14)


@pytest.mark.parametrize("ramp_end", [4.0, 7.3, 11.1])
def test_ramp_plus_noise_detected_within_one_period(ramp_end):
    table = throughput_table(synthetic_throughput(ramp_end))
    s = analyse(table, PERIOD, tolerance=0.1, smoothing_turns=1, reference_window_turns=3,
                hold_turns=1, record_turns=5)
    # Truth: the noiseless ramp enters the 10 % band at t_in = 0.9 ramp_end and stays. A centred
    # one-turn mean of a linear ramp equals the ramp at the centre, and the once-per-turn pulse
    # averages out over a whole turn, so the detector must report within one period of t_in.
    t_in = 0.9 * ramp_end
    assert t_in - PERIOD <= s["t_steady"] <= t_in + PERIOD
    assert s["t_record_start"] >= s["t_steady"]
    k = s["t_record_start"] / PERIOD
    assert abs(k - round(k)) < 1e-9                       # whole screw period
    assert s["t_record_start"] - s["t_steady"] < PERIOD   # the *next* multiple, not a later one


def test_never_steady_is_refused_with_values_and_advice():
    # a ramp that never ends: V keeps growing, so S stays large at the early times and the
    # smoothed signal never stays within 10 % of the late-window mean for a whole turn early on;
    # make it a strong oscillation with a 3-turn period so no one-turn window is steady either.
    t = np.arange(1, 1501) * DT
    frame = pd.concat([pd.DataFrame({"time": t, "station": n, "z": z,
                                     "volume": 1e-8 * (1 + 0.8 * np.sin(2 * np.pi * t / (3 * PERIOD)))})
                       for n, z in STATIONS.items()])
    with pytest.raises(SteadyStateError) as err:
        analyse(throughput_table(frame), PERIOD, 0.1, 1, 3, 1, 5)
    msg = str(err.value)
    assert "never became steady" in msg and "z3: S at the last full window" in msg and "What to change" in msg


def test_record_too_short_is_refused():
    table = throughput_table(synthetic_throughput(ramp_end=15.0, t_end=18.0))
    with pytest.raises(SteadyStateError, match="record ends"):
        analyse(table, PERIOD, 0.1, 1, 1, 1, 5)


def test_hold_requires_whole_window_and_nan_is_not_steady():
    dev = np.array([[np.nan], [0.05], [0.2], [0.05], [0.05], [0.05]])
    assert first_steady_index(dev, 0.1, 3) == 3
    assert first_steady_index(dev, 0.1, 5) is None


def test_next_period_start():
    assert next_period_start(20.0, 1.25) == 20.0
    assert next_period_start(20.01, 1.25) == 21.25
    assert next_period_start(0.41, 1.25, origin=0.4) == pytest.approx(1.65)
    assert next_period_start(0.4, 1.25, origin=0.4) == pytest.approx(0.4)


def test_phase_origin_shifts_the_recording_start():
    table = throughput_table(synthetic_throughput(ramp_end=4.0))
    s = analyse(table, PERIOD, 0.1, 1, 3, 1, 5, phase_origin=0.4)
    k = (s["t_record_start"] - 0.4) / PERIOD
    assert abs(k - round(k)) < 1e-9 and 0 <= s["t_record_start"] - s["t_steady"] < PERIOD


def test_bad_tables_are_refused():
    frame = synthetic_throughput(4.0, t_end=3.0)
    with pytest.raises(ValueError, match="irregular time axis"):
        throughput_table(frame[frame["time"].round(6) != 1.0])   # one interval missing on all stations
    with pytest.raises(ValueError, match="no row at time"):
        throughput_table(frame.drop(index=frame.index[(frame.station == "z2")][10]))
    bad = frame.copy()
    bad.loc[5, "volume"] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        throughput_table(bad)


def test_stage_leaves_a_diagnostic_plot_when_refusing(tmp_path):
    import json

    from workflow_scripts.bridge import steady_state as bridge_steady_state
    from workflow_scripts.common.config import load_config

    t = np.arange(1, 1501) * DT
    frame = pd.concat([pd.DataFrame({"time": t, "station": n, "z": z, "count": 1, "mean_vz": 0.01,
                                     "volume": 1e-8 * (1 + 0.8 * np.sin(2 * np.pi * t / (3 * PERIOD)))})
                       for n, z in STATIONS.items()])
    frame.to_csv(tmp_path / "throughput.csv", index=False)
    (tmp_path / "run.json").write_text(json.dumps({"timestep": 5e-6, "output_interval": DT, "screw_period": PERIOD}))
    with pytest.raises(SteadyStateError, match="Diagnostic plot"):
        bridge_steady_state.run(load_config(), tmp_path / "throughput.csv", tmp_path / "run.json",
                                tmp_path / "s.json", tmp_path / "s.csv", tmp_path / "s.png")
    assert (tmp_path / "s.failed.png").stat().st_size > 1000 and not (tmp_path / "s.json").exists()


def test_config_check_refuses_a_record_that_cannot_hold_the_aligned_turns():
    from workflow_scripts.common.config import load_config
    from workflow_scripts.common.validation import check_bridge_window

    assert check_bridge_window(load_config("ci")) == []
    # ci records [0.40, 1.65] s: with t* = 0 on whole multiples of T_S the first turn would be
    # [1.25, 2.50] s, which the record cannot hold -> refused before the DEM runs
    problems = check_bridge_window(load_config("ci", {"steady_state": {"phase_origin": "absolute"}}))
    assert [p.key for p in problems] == ["steady_state.phase_origin"]
    assert "past the DEM's end 1.65 s" in problems[0].rule
    long_ref = check_bridge_window(load_config("ci", {"steady_state": {"reference_window_turns": 2}}))
    assert [p.key for p in long_ref] == ["steady_state.reference_window_turns"]
    assert check_bridge_window(load_config("paper")) == []          # 23.75 s = 19 T_S, 5 turns recorded
