"""Tests of cavrheo.pressure and cavrheo.synth.pressure against known truth."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cavrheo import pressure
from cavrheo.alignment import align_clocks, initiation_time_s
from cavrheo.fracture import fracture_energy_j_m2
from cavrheo.pressure import CONFIG_KEYS, SENSOR_KEYS, analyse_sample_log, detect_events, parse_log
from cavrheo.reference import NEEDLE_INNER_RADIUS_UM, YOUNGS_MODULUS_KPA
from cavrheo.synth.pressure import DEMO_CALIBRATION, counts_to_kpa, simulate_arduino_log
from cavrheo.units import KPA_PER_PSI

FRAME_DT_S = 1 / 240
ROOT = Path(__file__).resolve().parents[1]


def analyse_log(path, *, calibration=None, events=None):
    """:func:`cavrheo.pressure.analyse_log` on the demo rig (the rig has no code default)."""
    rig = {**DEMO_CALIBRATION, **(calibration or {})}
    return pressure.analyse_log(path, calibration=rig, events=events)


def calibrate(value, **options):
    """:func:`cavrheo.pressure.calibrate` with the demo rig's sensor unless overridden."""
    return pressure.calibrate(value, **{k: DEMO_CALIBRATION[k] for k in SENSOR_KEYS} | options)


def draw_truth(rng: np.random.Generator, *, plateau_s: tuple[float, float] = (0.05, 0.4)):
    """Event times and Pc in the study's ranges (Pc of Table 3; seconds-long ramps)."""
    t_start = rng.uniform(1.5, 3.0)
    t_onset = t_start + rng.uniform(2.0, 12.0)
    return {
        "t_start_s": t_start,
        "t_onset_s": t_onset,
        "t_collapse_s": t_onset + rng.uniform(*plateau_s),
        "pc_kpa": rng.uniform(10.0, 17.0),
    }


def write_log(tmp_path, name: str, text: str):
    path = tmp_path / name
    path.write_text(text)
    return path


# ----------------------------------------------------------------------- generator


def test_generator_is_deterministic_and_parses():
    kwargs = dict(t_start_s=1.0, t_onset_s=3.0, t_collapse_s=3.2, pc_kpa=12.0, sample_rate_hz=200)
    a = simulate_arduino_log(**kwargs, rng=np.random.default_rng(3))
    b = simulate_arduino_log(**kwargs, rng=np.random.default_rng(3))
    c = simulate_arduino_log(**kwargs, rng=np.random.default_rng(4))
    assert a == b and a != c
    assert "Cavitation rig v1.2" in a and "ASDX30PG ready\nmillis,counts\n" in a
    parsed = parse_log(a)
    # Junk may take a line away (half-written); never more than the junk rate allows.
    expected = int(3.7 * 200) + 1
    assert expected - 10 <= parsed.time_s.size <= expected


def test_generator_counts_follow_the_asdx_transfer_function():
    """Noise-free, offset-free: the plateau count is floor(1024 (0.1 + 0.8 P / 30 psi))."""
    text = simulate_arduino_log(
        t_start_s=1.0, t_onset_s=2.0, t_collapse_s=2.5, pc_kpa=20.0, sample_rate_hz=100,
        rng=np.random.default_rng(0), zero_offset_counts=0.0, noise_counts=0.0,
        jitter_ms=0.0, junk_rate=0.0, banner=False,
    )  # fmt: skip
    parsed = parse_log(text)
    assert np.all(parsed.value[parsed.time_s < 1.0] == 102)  # floor(102.4)
    at_collapse = parsed.value[np.argmin(np.abs(parsed.time_s - 2.5005))]
    assert at_collapse == math.floor(1024 * (0.1 + 0.8 * 20.0 / (30 * KPA_PER_PSI)))


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(t_start_s=2.0, t_onset_s=1.0, t_collapse_s=3.0),
        dict(t_start_s=1.0, t_onset_s=2.0, t_collapse_s=3.0, pc_kpa=300.0),
        dict(t_start_s=1.0, t_onset_s=2.0, t_collapse_s=3.0, baseline_s=2.0),
        dict(t_start_s=1.0, t_onset_s=2.0, t_collapse_s=3.0, sample_rate_hz=0.0),
    ],
)
def test_generator_rejects_bad_arguments(kwargs):
    base = dict(pc_kpa=12.0, sample_rate_hz=100.0, rng=np.random.default_rng(0))
    with pytest.raises(ValueError):
        simulate_arduino_log(**{**base, **kwargs})


# -------------------------------------------------------------------------- parser

DATA = [(1000 + 10 * i, 400 + i) for i in range(20)]


@pytest.mark.parametrize("sep", [",", ";", "\t", " ", " , ", "  "])
@pytest.mark.parametrize("header", ["", "millis,counts\n", "Cavitation rig v1.2\nmillis;adc\n"])
def test_parser_separators_and_headers(sep, header):
    text = header + "".join(f"{t}{sep}{v}\r\n" for t, v in DATA)
    parsed = parse_log(text)
    np.testing.assert_array_equal(parsed.value, [v for _, v in DATA])
    np.testing.assert_allclose(parsed.time_s, [(t + 0.5) * 1e-3 for t, _ in DATA])
    assert parsed.n_lines == len(DATA) + header.count("\n")
    assert parsed.dropped == ({"text": header.count("\n")} if header else {})


def test_parser_counts_each_kind_of_junk():
    lines = [f"{t},{v}" for t, v in DATA]
    junk = [
        (3, ""),  # blank
        (5, "1040,404"),  # duplicate of the line before it
        (8, "107"),  # half-written
        (9, "1070,"),  # half-written (trailing separator stripped: one field)
        (12, "\x00\x13\xff\xfe"),  # binary
        (15, "ASDX30PG ready"),  # text
        (16, "1,2,3"),  # malformed
        (17, "1-2,5"),  # malformed: number characters, not a number
    ]
    for offset, (at, line) in enumerate(junk):
        lines.insert(at + offset, line)
    parsed = parse_log(("\n".join(lines) + "\n").encode("latin-1"))
    np.testing.assert_array_equal(parsed.value, [v for _, v in DATA])
    assert parsed.dropped == {
        "blank": 1, "duplicate": 1, "malformed": 4, "binary": 1, "text": 1,
    }  # fmt: skip
    assert parsed.n_lines == len(lines)
    assert parsed.n_dropped + parsed.value.size == parsed.n_lines


def test_parser_drops_a_line_fused_with_a_half_written_one():
    lines = [f"{t},{v}" for t, v in DATA]
    lines[10] = "10" + lines[10]  # "10" + "1100,410": a stamp 1000x too large
    parsed = parse_log("\n".join(lines))
    assert parsed.dropped == {"time_glitch": 1}
    assert parsed.value.size == len(DATA) - 1


def test_parser_unrolls_a_millis_reset():
    first = [(50_000 + 10 * i, 300) for i in range(50)]
    second = [(5 + 10 * i, 310) for i in range(50)]
    parsed = parse_log("\n".join(f"{t},{v}" for t, v in first + second))
    assert parsed.n_resets == 1 and parsed.n_wraps == 0
    steps = np.diff(parsed.time_s)
    # The reset's length is unknown: the new segment follows one typical step later.
    np.testing.assert_allclose(steps, 0.010, atol=1e-9)


def test_parser_unrolls_a_micros_wrap():
    stamps = (2**32 - 50_000 + 1000 * np.arange(100)) % 2**32
    parsed = parse_log("\n".join(f"{t},500" for t in stamps), time_unit="us")
    assert parsed.n_wraps == 1 and parsed.n_resets == 0
    np.testing.assert_allclose(np.diff(parsed.time_s), 1e-3, atol=1e-9)


def test_parser_sorts_jittered_stamps():
    stamps = [1000, 1002, 1001, 1003, 1005, 1004]
    parsed = parse_log("\n".join(f"{t},{i}" for i, t in enumerate(stamps)))
    assert np.all(np.diff(parsed.time_s) > 0)
    np.testing.assert_array_equal(parsed.value, [0, 2, 1, 3, 5, 4])


def test_parser_keeps_repeated_samples_at_high_rates():
    """At 2 kHz two true samples share a millis stamp and often a count: never drop them."""
    parsed = parse_log("".join(f"{1000 + i // 2},{500}\n" for i in range(40)))
    assert parsed.value.size == 40 and parsed.dropped == {}


def test_parser_empty_and_junk_only():
    assert parse_log(b"").n_lines == 0
    parsed = parse_log("hello\n\n\x01\x02\n\ud800\udcff,5\n")
    assert parsed.time_s.size == 0 and parsed.n_dropped == parsed.n_lines == 4
    assert parsed.dropped == {"text": 1, "blank": 1, "binary": 2}


junk_line = st.one_of(
    st.text(max_size=30),
    st.binary(max_size=30).map(lambda b: b.decode("latin-1")),
    st.from_regex(r"[0-9,;. \t+eE-]{0,20}", fullmatch=True),
)


@settings(max_examples=150, deadline=None)
@given(st.lists(junk_line, max_size=30))
def test_parser_never_crashes_on_junk(lines):
    parsed = parse_log("\n".join(lines).encode("utf-8", "surrogatepass"))
    assert parsed.time_s.size == parsed.value.size
    assert parsed.n_dropped + parsed.value.size == parsed.n_lines


def _is_data_line(line: str) -> bool:
    """Whether the parser's grammar would take the line as a sample."""
    fields = line.replace(";", ",").replace("\t", ",").replace(" ", ",").split(",")
    fields = [f for f in fields if f]
    if len(fields) != 2 or not fields[0].isdigit():
        return False
    try:
        return math.isfinite(float(fields[1]))
    except ValueError:
        return False


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    # A pressure trace: a walk of small steps (a lone far reading is a value glitch).
    st.lists(st.integers(-3, 3), min_size=1, max_size=60).map(lambda d: list(500 + np.cumsum(d))),
    st.lists(junk_line.filter(lambda s: "\n" not in s and "\r" not in s), max_size=40),
    st.randoms(use_true_random=False),
    st.sampled_from([",", ";", "\t", " "]),
)
def test_parser_never_loses_valid_lines(values, junk, random, sep):
    """Valid lines (increasing stamps, 10 ms apart) survive any junk in between."""
    junk = [j for j in junk if not _is_data_line(j) and not any(c in j for c in "\x0b\x0c")]
    lines = [f"{1000 + 10 * i}{sep}{v}" for i, v in enumerate(values)]
    for j in junk:
        lines.insert(random.randrange(len(lines) + 1), j)
    parsed = parse_log("\n".join(lines).encode("utf-8", "surrogatepass"))
    np.testing.assert_array_equal(parsed.value, values)
    np.testing.assert_allclose(parsed.time_s, (1000.5 + 10 * np.arange(len(values))) * 1e-3)


# --------------------------------------------------------------------- calibration


def test_calibration_counts_match_the_physics_notes():
    """docs/physics.md section 3: P[kPa] = (N/1024 - 0.1) 206.843 / 0.8 ~ 0.2525 N - 25.86."""
    counts = np.array([102.4, 300.0, 921.6])
    kpa, saturated = calibrate(counts)
    np.testing.assert_allclose(kpa, (counts / 1024 - 0.1) * 206.843 / 0.8, rtol=1e-5)
    np.testing.assert_allclose(kpa, 0.2525 * counts - 25.86, atol=0.02)
    np.testing.assert_allclose(kpa, counts_to_kpa(counts), rtol=1e-12)
    assert not saturated.any()


def test_calibration_units_agree():
    p_kpa = np.array([0.0, 12.0, 150.0])
    fraction = 0.1 + 0.8 * p_kpa / (30 * KPA_PER_PSI)
    for value, unit in (
        (fraction * 1024, "counts"),
        (fraction * 5.0, "volts"),
        (p_kpa, "kpa"),
        (p_kpa / KPA_PER_PSI, "psi"),
    ):
        kpa, _ = calibrate(value, value_unit=unit)
        np.testing.assert_allclose(kpa, p_kpa, atol=1e-9)
    # A 3.3 V ADC reference on a 5 V ratiometric sensor: counts mean 3.3/5 as much.
    kpa, _ = calibrate(fraction * 1024 * 5.0 / 3.3, adc_ref_v=3.3)
    np.testing.assert_allclose(kpa, p_kpa, atol=1e-9)


def test_calibration_flags_saturation_outside_the_band():
    # 1 % of supply margin = 10.24 counts either side of 102.4 .. 921.6.
    _, saturated = calibrate(np.array([0, 92, 99, 500, 931, 932, 1023]))
    np.testing.assert_array_equal(saturated, [True, True, False, False, False, True, True])


def test_calibration_rejects_bad_settings():
    with pytest.raises(ValueError, match="value_unit"):
        calibrate(np.ones(3), value_unit="bar")
    with pytest.raises(ValueError, match="band_low"):
        calibrate(np.ones(3), band_low=0.9, band_high=0.1)


# -------------------------------------------------------------------------- events

RATES_HZ = [50, 100, 240, 1000, 2000]


@pytest.mark.parametrize("rate_hz", RATES_HZ)
@pytest.mark.parametrize("seed", [0, 1])
def test_events_recover_truth_across_rates(tmp_path, rate_hz, seed):
    rng = np.random.default_rng([rate_hz, seed])
    truth = draw_truth(rng)
    path = write_log(
        tmp_path, "log.txt", simulate_arduino_log(**truth, sample_rate_hz=rate_hz, rng=rng)
    )
    result = analyse_log(path)
    assert result.ok, result.reason
    # Spec: Pc within 0.3 kPa (~1 count); the local fit averages the plateau's noise.
    assert abs(result.pc_kpa - truth["pc_kpa"]) < 0.3
    # The start is a kink in a noisy ramp: its se is statistical (a few ms at >= 240 Hz,
    # up to ~15 ms at 50 Hz) plus <= 0.03 count of dither bias over the ramp slope; 4 se
    # + 5 ms covers both without hiding a real failure (a wrong kink is seconds off).
    assert abs(result.t_start_s - truth["t_start_s"]) < 4 * result.t_start_se_s + 0.005
    # The collapse is bracketed by two samples and refined by the decay fit: within
    # 3 ms at every rate (the bracket alone is 20 ms at 50 Hz).
    assert abs(result.t_collapse_s - truth["t_collapse_s"]) < 0.003
    assert result.sample_rate_hz == pytest.approx(rate_hz, rel=0.01)


@pytest.mark.parametrize("rate_hz", [100, 1000])
def test_events_with_a_long_slow_plateau(tmp_path, rate_hz):
    """A 1 s plateau that rises by under a count: Pc is still the value at the drop."""
    rng = np.random.default_rng(11)
    truth = {"t_start_s": 2.0, "t_onset_s": 6.0, "t_collapse_s": 7.0, "pc_kpa": 14.0}
    text = simulate_arduino_log(**truth, sample_rate_hz=rate_hz, rng=rng)
    result = analyse_log(write_log(tmp_path, "slow.txt", text))
    assert result.ok
    assert abs(result.pc_kpa - truth["pc_kpa"]) < 0.3  # spec tolerance
    assert abs(result.t_collapse_s - truth["t_collapse_s"]) < 0.003  # as above


@pytest.mark.parametrize(
    ("seed", "sample", "rate_ul_min"),
    [(20261214, "E_8000_b1", 8000), (4, "E_8000_b2", 8000), (1, "E_8000_b3", 8000)],
)
def test_collapse_after_an_onset_peak_is_the_final_drop(tmp_path, seed, sample, rate_ul_min):
    """A log that peaks at the onset and falls to a lower growth plateau (the demo's
    balance model at fast inflation): the collapse is the final drop, not the fall
    after the onset peak (before: 110, 91 and 8 ms early, Pc the onset peak)."""
    from cavrheo.synth.dataset import sample_log, sample_truth

    gel, batch = sample.split("_")[0], int(sample[-1])
    truth = sample_truth(sample, gel, batch, rate_ul_min, seed=seed, pressure_model="balance")
    result = analyse_log(write_log(tmp_path, "log.txt", sample_log(truth, seed=seed)))
    assert result.ok, result.reason
    assert abs(result.t_collapse_s - truth.t_collapse_s) < 0.003  # as across rates
    assert abs(result.pc_kpa - truth.pc_kpa) < 0.3  # spec tolerance


def test_pc_beats_the_raw_maximum(tmp_path):
    """The raw maximum of a noisy plateau overshoots Pc; the local fit does not."""
    errors_fit, errors_max = [], []
    for seed in range(6):
        rng = np.random.default_rng(seed)
        truth = draw_truth(rng)
        text = simulate_arduino_log(**truth, sample_rate_hz=1000, rng=rng, noise_counts=1.0)
        result = analyse_log(write_log(tmp_path, f"n{seed}.txt", text))
        errors_fit.append(abs(result.pc_kpa - truth["pc_kpa"]))
        errors_max.append(abs(result.table["pressure_kpa"].max() - truth["pc_kpa"]))
    # Noise of 1 count sd: the maximum of ~10^4 samples sits ~3.5 sd (0.9 kPa) high.
    assert np.median(errors_max) > 0.5
    assert max(errors_fit) < 0.3


def test_table_is_calibrated_gauge_with_the_offset_removed(tmp_path):
    rng = np.random.default_rng(5)
    truth = draw_truth(rng)
    text = simulate_arduino_log(**truth, sample_rate_hz=500, rng=rng, zero_offset_counts=3.0)
    result = analyse_log(write_log(tmp_path, "z.txt", text))
    baseline = result.table[result.table["time_s"] < truth["t_start_s"] - 0.05]["pressure_kpa"]
    # The clipped baseline mean is zero by construction. The removed offset is the 3
    # counts less the ADC's floor (-0.5 count on average): 2.5 counts = 0.631 kPa, to
    # within the se of a ~1000-sample mean (0.01 kPa) times a margin.
    assert abs(baseline.mean()) < 0.01
    assert result.baseline_kpa == pytest.approx(2.5 * 0.2525, abs=0.03)
    assert list(result.table.columns[:2]) == ["time_s", "pressure_kpa"]


@pytest.mark.parametrize("unit", ["volts", "kpa", "psi"])
def test_value_units_end_to_end(tmp_path, unit):
    """The same capture logged as volts, kPa or psi gives the same Pc and events."""
    rng = np.random.default_rng(17)
    truth = draw_truth(rng)
    text = simulate_arduino_log(**truth, sample_rate_hz=500, rng=rng, junk_rate=0.0)
    lines = text.splitlines()
    data = [x.split(",") for x in lines[3:]]
    counts = np.array([float(c) for _, c in data])
    kpa = counts_to_kpa(counts)
    value = {"volts": counts / 1024 * 5.0, "kpa": kpa, "psi": kpa / KPA_PER_PSI}[unit]
    body = [f"{m};{v:.6f}" for (m, _), v in zip(data, value, strict=True)]
    counts_result = analyse_log(write_log(tmp_path, "c.txt", text))
    result = analyse_log(
        write_log(tmp_path, "u.txt", "\n".join(body)), calibration={"value_unit": unit}
    )
    assert result.ok
    # Same samples, six decimals: identical events up to the noise-floor difference (the
    # count-resolution floor applies to counts only), far below the tolerances.
    assert result.pc_kpa == pytest.approx(counts_result.pc_kpa, abs=0.02)
    assert result.t_collapse_s == pytest.approx(counts_result.t_collapse_s, abs=5e-4)
    assert abs(result.pc_kpa - truth["pc_kpa"]) < 0.3


def test_explicit_baseline_window(tmp_path):
    rng = np.random.default_rng(19)
    truth = draw_truth(rng)
    text = simulate_arduino_log(**truth, sample_rate_hz=200, rng=rng, zero_offset_counts=-2.0)
    path = write_log(tmp_path, "b.txt", text)
    auto = analyse_log(path)
    given = analyse_log(path, events={"baseline_s": 1.0})
    # Both windows lie in the flat pre-inflation stretch: same zero within a few se.
    assert given.baseline_kpa == pytest.approx(auto.baseline_kpa, abs=0.03)
    assert abs(given.pc_kpa - truth["pc_kpa"]) < 0.3


def test_analyse_log_failures_and_flags(tmp_path):
    flat = "".join(f"{10 * i},{102}\n" for i in range(500))
    result = analyse_log(write_log(tmp_path, "flat.txt", flat))
    assert not result.ok and "no inflation" in result.reason and "flat.txt" in result.reason

    empty = analyse_log(write_log(tmp_path, "empty.txt", "Cavitation rig v1.2\n"))
    assert not empty.ok and "no data lines" in empty.reason

    rng = np.random.default_rng(2)
    truth = draw_truth(rng)
    junky = simulate_arduino_log(**truth, sample_rate_hz=100, rng=rng, junk_rate=0.3)
    result = analyse_log(
        write_log(tmp_path, "junk.txt", junky), events={"max_dropped_fraction": 0.05}
    )
    assert result.ok and result.flagged and "lines dropped" in result.reason

    with pytest.raises(ValueError, match="unknown events key"):
        analyse_log(write_log(tmp_path, "x.txt", flat), events={"baseline": 1.0})
    with pytest.raises(FileNotFoundError):
        analyse_log(tmp_path / "missing.txt")


def test_log_started_in_the_rise(tmp_path):
    """No baseline: no start, no zero; Pc and the collapse are still found (flagged)."""
    rng = np.random.default_rng(4)
    truth = {"t_start_s": 1.0, "t_onset_s": 6.0, "t_collapse_s": 6.2, "pc_kpa": 12.0}
    text = simulate_arduino_log(**truth, sample_rate_hz=200, rng=rng, zero_offset_counts=0.0)
    lines = text.splitlines()
    late = [x for x in lines[3:] if x.count(",") == 1 and int(x.split(",")[0]) > 3000]
    result = analyse_log(write_log(tmp_path, "late.txt", "\n".join(late)))
    assert result.ok and math.isnan(result.t_start_s)
    assert any("no pre-inflation baseline" in f for f in result.flags)
    # Zero not removed: Pc carries the ADC floor's -0.5 count (0.13 kPa); 0.3 as above.
    assert abs(result.pc_kpa - truth["pc_kpa"]) < 0.3
    assert abs(result.t_collapse_s - truth["t_collapse_s"]) < 0.003


def test_events_survive_single_sample_spikes(tmp_path):
    """A count stuck at 1023 or 0 for one sample, on the plateau: median filter and
    Huber fit ignore it, and one low sample is not taken for the collapse."""
    rng = np.random.default_rng(8)
    truth = {"t_start_s": 1.0, "t_onset_s": 5.0, "t_collapse_s": 5.3, "pc_kpa": 13.0}
    text = simulate_arduino_log(**truth, sample_rate_hz=500, rng=rng, junk_rate=0.0)
    lines = text.splitlines()
    for stamp, count in ((5100, 1023), (5200, 0), (5280, 0)):
        at = next(i for i, x in enumerate(lines[3:], 3) if int(x.split(",")[0]) >= stamp)
        lines[at] = f"{lines[at].split(',')[0]},{count}"
    result = analyse_log(write_log(tmp_path, "spiky.txt", "\n".join(lines)))
    assert result.ok
    assert abs(result.pc_kpa - truth["pc_kpa"]) < 0.3  # spec tolerance
    assert abs(result.t_collapse_s - truth["t_collapse_s"]) < 0.003  # as across rates


def test_reset_before_the_inflation(tmp_path):
    """Opening the serial monitor resets an UNO: a stretch of old stamps, a new banner,
    then the run from millis 0. Flagged; only the run's segment is searched for events,
    which keep their gaps on the unrolled clock."""
    rng = np.random.default_rng(23)
    truth = {"t_start_s": 1.5, "t_onset_s": 5.0, "t_collapse_s": 5.2, "pc_kpa": 12.0}
    text = simulate_arduino_log(**truth, sample_rate_hz=200, rng=rng)
    # The old stretch: the pressurised tail of an earlier run (5 kPa), later stamps.
    old = "".join(f"{90_000 + 5 * i},{122 + i % 2}\n" for i in range(100))
    result = analyse_log(write_log(tmp_path, "r.txt", old + text))
    assert result.ok and result.n_resets == 1
    assert any("reset" in f for f in result.flags)
    # Durations within one segment are untouched by the unrolling: same tolerances as
    # across rates (start se ~5 ms at 200 Hz; collapse 3 ms).
    duration = result.t_collapse_s - result.t_start_s
    assert abs(duration - (truth["t_collapse_s"] - truth["t_start_s"])) < 0.03
    assert abs(result.pc_kpa - truth["pc_kpa"]) < 0.3


def test_detect_events_rejects_bad_input():
    t = np.linspace(0.0, 1.0, 100)
    with pytest.raises(ValueError, match="sorted"):
        detect_events(t[::-1], np.zeros(100))
    with pytest.raises(ValueError, match="equal length"):
        detect_events(t, np.zeros(99))
    with pytest.raises(ValueError, match="drop_level"):
        detect_events(t, np.zeros(100), drop_level=1.5)
    assert not detect_events(t[:10], np.zeros(10)).ok


def test_saturated_peak_fails(tmp_path):
    rng = np.random.default_rng(9)
    truth = {"t_start_s": 1.0, "t_onset_s": 3.0, "t_collapse_s": 3.2, "pc_kpa": 16.0}
    text = simulate_arduino_log(
        **truth, sample_rate_hz=200, rng=rng, junk_rate=0.0, zero_offset_counts=0.0
    )
    # Stretch the counts 14x about the zero: the 16 kPa peak (63 counts up) lands at
    # ~985 counts, beyond the band's top (921.6 + 10.24 margin), below the ADC's 1023.
    lines = text.splitlines()
    stretched = [f"{m},{102 + 14 * (int(c) - 102)}" for m, c in (x.split(",") for x in lines[3:])]
    result = analyse_log(write_log(tmp_path, "s.txt", "\n".join(lines[:3] + stretched)))
    assert result.saturated > 0
    assert not result.ok and "saturated" in result.reason


# ------------------------------------------------------------------ Gc from a log


def test_gc_within_three_percent_from_a_synthetic_log(tmp_path):
    """Spec: Gc within 3 %; Gc ~ Pc^2, so a 0.3 kPa Pc error is ~5 % at 12 kPa: the
    fit must do better than the Pc tolerance, which it does (se ~0.05-0.2 kPa)."""
    rng = np.random.default_rng(21)
    truth = draw_truth(rng)
    text = simulate_arduino_log(**truth, sample_rate_hz=500, rng=rng)
    result = analyse_log(write_log(tmp_path, "g.txt", text))
    gel = {
        "needle_radius_um": NEEDLE_INNER_RADIUS_UM,
        "youngs_modulus_kpa": YOUNGS_MODULUS_KPA["E"],
    }
    gc = fracture_energy_j_m2(result.pc_kpa, **gel)
    gc_true = fracture_energy_j_m2(truth["pc_kpa"], **gel)
    assert abs(gc / gc_true - 1) < 0.03


# ------------------------------------------------- clocks, through a simulated log


def movie_times(truth: dict, offset_s: float) -> tuple[float, float]:
    """A 240 fps movie started ``offset_s`` after boot: the first frame showing the
    bubble (first frame at or after the onset) and the first frame after the collapse."""
    onset_movie = math.ceil((truth["t_onset_s"] - offset_s) / FRAME_DT_S) * FRAME_DT_S
    collapse_movie = math.ceil((truth["t_collapse_s"] - offset_s) / FRAME_DT_S) * FRAME_DT_S
    return onset_movie, collapse_movie


@pytest.mark.parametrize("rate_hz", [100, 500, 2000])
def test_initiation_time_through_the_movie(tmp_path, rate_hz):
    rng = np.random.default_rng([7, rate_hz])
    truth = draw_truth(rng)
    offset_true = truth["t_start_s"] + 0.7 + rng.uniform(0, 1)
    text = simulate_arduino_log(**truth, sample_rate_hz=rate_hz, rng=rng)
    result = analyse_log(write_log(tmp_path, "i.txt", text))
    onset_movie, collapse_movie = movie_times(truth, offset_true)
    alignment = align_clocks(
        result.t_collapse_s, collapse_movie, pressure_dt_s=1 / rate_hz, frame_dt_s=FRAME_DT_S
    )
    # Both collapse estimates within a frame: the offset is good to ~one frame.
    assert abs(alignment.offset_s - offset_true) < FRAME_DT_S + 0.003
    init = initiation_time_s(
        result.t_start_s,
        t_start_se_s=result.t_start_se_s,
        t_first_detected_movie_s=onset_movie,
        alignment=alignment,
        frame_dt_s=FRAME_DT_S,
    )
    assert init.ok and init.method == "movie"
    t_init_true = truth["t_onset_s"] - truth["t_start_s"]
    # Spec: t_init within 20 ms (frame quantisation twice, ~8 ms, plus the start's error).
    assert abs(init.t_init_s - t_init_true) < 0.020


def test_onset_kink_when_the_plateau_is_clearly_slower(tmp_path):
    """A short ramp and a long plateau make a clear kink: the pressure alone finds it."""
    rng = np.random.default_rng(13)
    truth = {"t_start_s": 2.0, "t_onset_s": 3.0, "t_collapse_s": 3.8, "pc_kpa": 15.0}
    text = simulate_arduino_log(**truth, sample_rate_hz=1000, rng=rng)
    result = analyse_log(write_log(tmp_path, "k.txt", text))
    assert result.onset_resolved
    # Slope falls from 14.3 to ~1 kPa/s: the kink is sharp to a few tens of ms.
    assert abs(result.t_onset_s - truth["t_onset_s"]) < 0.05


# ------------------------------------------------------------------- the pressure stage


def test_analyse_sample_log_record_and_statuses(tmp_path):
    """The stage's record carries the result's values under the side file's names; no
    log flags, an unreadable log fails, a clean log is ok."""
    rng = np.random.default_rng(31)
    truth = draw_truth(rng)
    path = write_log(tmp_path, "s.txt", simulate_arduino_log(**truth, sample_rate_hz=500, rng=rng))
    table, meta, result = analyse_sample_log(path, calibration=DEMO_CALIBRATION)
    assert meta["log"] == path and meta["status"] in ("ok", "flagged")
    assert table is result.table and list(table.columns) == ["time_s", "pressure_kpa"]
    assert meta["pc_kpa"] == result.pc_kpa and abs(meta["pc_kpa"] - truth["pc_kpa"]) < 0.3
    for name in ("t_start_s", "t_onset_s", "t_collapse_s", "baseline_kpa", "noise_sd_kpa"):
        assert meta[name] == getattr(result, name)  # EventTimes fields, one definition
    assert set(result.event_times()) <= set(meta)
    table, meta, result = analyse_sample_log("", calibration={})
    assert meta["status"] == "flagged" and meta["reason"] == "no pressure log" and result is None
    assert table.empty and list(table.columns) == ["time_s", "pressure_kpa"]
    missing = tmp_path / "missing.txt"
    _, meta, result = analyse_sample_log(missing, calibration=DEMO_CALIBRATION)
    assert meta["status"] == "failed" and str(missing) in meta["reason"] and result is None
    # The rig's keys have no default in code: a block without one fails naming it.
    rig = {k: v for k, v in DEMO_CALIBRATION.items() if k != "range_psi"}
    _, meta, result = analyse_sample_log(path, calibration=rig)
    assert meta["status"] == "failed" and "lacks range_psi" in meta["reason"] and result is None


def test_the_rig_has_one_source():
    """The config's pressure: block sets every rig key, code holds no default for one, and
    the shipped config decodes the demo's logs (it equals the demo rig)."""
    block = yaml.safe_load((ROOT / "config" / "config.yaml").read_text())["pressure"]
    assert set(block) == set(CONFIG_KEYS) and block == DEMO_CALIBRATION
    defaults = {**pressure.CALIBRATION_DEFAULTS, **pressure.EVENTS_DEFAULTS}
    assert not set(defaults) & set(CONFIG_KEYS)
    with pytest.raises(TypeError):
        pressure.calibrate(np.ones(3))


def test_collapse_on_steady_times_is_closer_to_the_truth_than_on_the_stamps(tmp_path):
    """Balance-demo logs at 200-1000 Hz: the collapse fitted on the stamps' index line
    (the default) is within 3 se of the drawn collapse, and its rms error is below the
    stamps' (measured over 108 logs: 0.17 against 0.31 ms at 1 kHz)."""
    from cavrheo.synth.dataset import sample_log, sample_truth

    errors = {True: [], False: []}
    for sample, gel, batch, rate in (
        ("E_0500_b1", "E", 1, 500), ("VE_1000_b2", "VE", 2, 1000), ("E_2000_b3", "E", 3, 2000),
        ("VE_4000_b1", "VE", 1, 4000), ("E_8000_b2", "E", 2, 8000), ("VE_0500_b3", "VE", 3, 500),
    ):  # fmt: skip
        truth = sample_truth(sample, gel, batch, rate, seed=3, pressure_model="balance")
        path = write_log(tmp_path, f"{sample}.txt", sample_log(truth, seed=3))
        for steady in (True, False):
            res = analyse_log(path, events={"steady_times": steady})
            err = res.t_collapse_s - truth.t_collapse_s
            errors[steady].append(err)
            if steady and truth.sample_rate_hz >= 200:
                assert res.t_collapse_times == "steady"
                assert abs(err) < 3 * res.t_collapse_se_s, sample
    rms = {k: math.sqrt(np.mean(np.square(v))) for k, v in errors.items()}
    assert rms[True] < rms[False]


@pytest.mark.parametrize("cut", ["10", "1", "5"])
def test_parser_drops_a_line_cut_inside_its_value(cut):
    """``1100,4`` for ``1100,410``: a lone reading far from both neighbours is a glitch."""
    rng = np.random.default_rng(3)
    values = np.round(410 + rng.normal(0, 0.7, 200)).astype(int)
    lines = [f"{1000 + 10 * i},{v}" for i, v in enumerate(values)]
    lines[100] = f"{1000 + 10 * 100},{cut}"
    parsed = parse_log("\n".join(lines))
    assert parsed.dropped == {"value_glitch": 1}
    assert parsed.value.size == 199 and parsed.value.min() >= 400


def test_parser_keeps_steps_ramps_and_a_sharp_peak():
    """A collapse (a step down), a fast rise and a one-sample peak are not glitches."""
    t = np.arange(300)
    values = np.where(t < 150, 205 + 2 * t, 100).astype(float)  # ramp, then a step down
    values[149] = values[148] + 40  # the sharp peak right before the step
    values[200] = 100 + 3  # a small wobble after it
    parsed = parse_log("\n".join(f"{1000 + 10 * i},{v:.0f}" for i, v in enumerate(values)))
    assert parsed.dropped == {}
    np.testing.assert_array_equal(parsed.value, values)


@pytest.mark.parametrize("where", ["baseline", "ramp", "peak"])
def test_a_cut_value_neither_flags_the_sample_nor_moves_pc(tmp_path, where):
    """A line cut inside its value (below the sensor band, or a low reading at the peak)
    is dropped and counted; no "outside the sensor band" flag, Pc and the events hold."""
    rng = np.random.default_rng(21)
    truth = draw_truth(rng)
    text = simulate_arduino_log(**truth, sample_rate_hz=100, rng=rng, junk_rate=0.0)
    at = {
        "baseline": truth["t_start_s"] / 2,
        "ramp": (truth["t_start_s"] + truth["t_onset_s"]) / 2,
        "peak": truth["t_collapse_s"] - 0.02,
    }[where]
    lines = text.splitlines()
    data = [i for i, line in enumerate(lines) if _is_data_line(line)]
    stamps = np.array([int(lines[i].split(",")[0]) for i in data])
    i = data[int(np.argmin(np.abs(stamps * 1e-3 - at)))]
    stamp, value = lines[i].split(",")
    lines[i] = f"{stamp},{value[:-1]}"  # the last digit never reached the port
    clean = analyse_log(write_log(tmp_path, "clean.txt", text))
    cut = analyse_log(write_log(tmp_path, "cut.txt", "\n".join(lines) + "\n"))
    assert cut.ok and cut.reason == clean.reason, cut.reason
    assert cut.dropped.get("value_glitch") == 1 and cut.saturated == 0
    assert cut.pc_kpa == pytest.approx(clean.pc_kpa, abs=0.05)
    assert cut.t_collapse_s == pytest.approx(clean.t_collapse_s, abs=1e-3)
    assert abs(cut.pc_kpa - truth["pc_kpa"]) < 0.3
