import numpy as np
import pytest

from shared.kinematics import (
    ArmGeometry,
    Calibration,
    CalibrationError,
    CalibrationRangeError,
    default_calibration,
    expand_to_chambers,
    fit_calibration,
    inverse,
    load_calibration,
    read_measurements,
    save_calibration,
)
from shared.kinematics.calibration import (
    DEFAULT_MEASUREMENTS_FILE,
    calibrated_geometry,
    data_path,
    dumps_calibration,
    loads_calibration,
)
from shared.kinematics.measurements import parse_measurements


def _csv(rows, header="chamber,pressure_kpa,length_mm"):
    return header + "\n" + "\n".join(rows) + "\n"


def _synthetic(
    bend=lambda p: 100 + 0.5 * p, elong=lambda p: 60 + 0.6 * p, pressures=range(0, 101, 10)
):
    rows = [f"bending,{p},{bend(p):.4f}" for p in pressures]
    rows += [f"elongation,{p},{elong(p):.4f}" for p in pressures]
    return _csv(rows)


def test_default_calibration_fits_the_default_arm(geometry):
    cal = default_calibration()
    cal.check_geometry(geometry)
    assert cal.bending.rest_length_m == geometry.bending_length_m
    assert cal.elongation.rest_length_m == geometry.elongation_min_m
    assert cal.differential_limits_pa == (150e3, 150e3, 150e3, 150e3)


def test_shipped_calibration_is_the_fit_of_the_shipped_measurements():
    meas = read_measurements(data_path(DEFAULT_MEASUREMENTS_FILE))
    cal, report = fit_calibration(meas, max_differential_pa={"bending": 150e3, "elongation": 150e3})
    shipped = default_calibration()
    for a, b in ((cal.bending, shipped.bending), (cal.elongation, shipped.elongation)):
        np.testing.assert_allclose(a.pressure_pa, b.pressure_pa)
        np.testing.assert_allclose(a.length_m, b.length_m, atol=1e-12)
    # residuals at the level of the simulated noise (0.15 / 0.20 mm rms)
    assert report.rms_m("bending") < 0.3e-3 and report.rms_m("elongation") < 0.4e-3


def test_fit_recovers_a_known_curve_and_inverts_exactly():
    text = _synthetic(bend=lambda p: 100 + 60 * (1 - np.exp(-p / 80)), pressures=range(0, 161, 8))
    cal, report = fit_calibration(parse_measurements(text), degree=5)
    p = np.linspace(0, 160e3, 1001)
    truth = (100 + 60 * (1 - np.exp(-p / 80e3))) * 1e-3
    assert np.max(np.abs(cal.bending.length(p) - truth)) < 0.1e-3
    assert report.max_abs_m("bending") < 0.1e-3
    # both directions vectorised and exact inverses of each other
    lengths = cal.bending.length(p.reshape(7, 143))
    assert lengths.shape == (7, 143)
    np.testing.assert_allclose(cal.bending.pressure(lengths), p.reshape(7, 143), atol=1e-6)
    assert np.all(np.diff(cal.bending.length_m) > 0)


def test_lengths_pressures_round_trip(geometry):
    cal = default_calibration()
    pts = np.array([[-0.11, -0.064, -0.27], [0.0, 0.0, -0.3], [0.1, 0.05, -0.28]])
    lengths = inverse(pts, geometry)
    pressures = cal.lengths_to_pressures(lengths)
    assert pressures.shape == (3, 4)
    np.testing.assert_array_equal(pressures[1, :3], 0.0)  # straight: bending chambers unpressurised
    assert np.all(np.min(pressures[:, :3], axis=1) == 0.0)  # one chamber at its initial length
    np.testing.assert_allclose(cal.pressures_to_lengths(pressures), lengths, atol=1e-12)
    seven = expand_to_chambers(pressures)
    assert seven.shape == (3, 7)
    np.testing.assert_array_equal(seven[:, 3:6], pressures[:, :3])  # segment 2 = segment 1
    np.testing.assert_array_equal(seven[:, 6], pressures[:, 3])


def test_out_of_range_is_refused_not_clipped():
    cal = default_calibration()
    with pytest.raises(CalibrationRangeError, match="bending length"):
        cal.lengths_to_pressures([0.099, 0.1, 0.1, 0.1])
    with pytest.raises(CalibrationRangeError, match="elongation length"):
        cal.lengths_to_pressures([0.1, 0.1, 0.1, 0.2])
    with pytest.raises(CalibrationRangeError, match="pressure"):
        cal.pressures_to_lengths([0.0, 0.0, 0.0, 200e3])
    with pytest.raises(CalibrationRangeError):
        cal.pressures_to_lengths([-1.0, 0.0, 0.0, 0.0])


@pytest.mark.parametrize(
    "text, word",
    [
        (
            _csv(
                ["bending,0,100", "bending,10,105", "bending,20,110"]
                + [f"elongation,{p},{60 + p}" for p in range(0, 60, 10)]
            ),
            "too few points",
        ),
        (_synthetic(bend=lambda p: 100 + 0.5 * p - (8 if p == 50 else 0)), "non-monotone"),
        (_synthetic(bend=lambda p: 100.0), "non-monotone"),
        (_synthetic().replace("pressure_kpa", "pressure_atm"), "unknown unit"),
        (_synthetic().replace("length_mm", "length_m"), "implausible"),
        (
            _synthetic().replace("pressure_kpa", "pressure_pa").replace("length_mm", "length_km"),
            "unknown unit",
        ),
        (
            _synthetic().replace("chamber,pressure_kpa,length_mm", "chamber,pressure,length_mm"),
            "unknown unit",
        ),
        (
            _synthetic()
            .replace("chamber,pressure_kpa,length_mm", "chamber,pressure_kpa,length_mm")
            .replace("pressure_kpa", "pressure_mpa"),
            "implausible",
        ),
        (_synthetic().replace("chamber,", "kind,"), "header"),
        (_csv([f"bending,{p},{100 + p}" for p in range(0, 60, 10)]), "elongation"),
        (_synthetic().replace("bending,10,", "gripper,10,"), "not one of"),
        (_synthetic().replace("bending,20,110.0000", "bending,20,abc"), "not a number"),
        (_synthetic().replace("bending,30,", "bending,-30,"), "implausible"),
        ("", "no data"),
    ],
)
def test_measurement_errors_are_clear(text, word):
    with pytest.raises(CalibrationError, match=word):
        fit_calibration(parse_measurements(text, "m.csv"))


def test_noise_within_tolerance_is_accepted():
    noisy = _synthetic(
        bend=lambda p: 100 + 0.5 * p - (0.3 if p == 50 else 0) + (0.3 if p == 40 else 0)
    )
    cal, report = fit_calibration(parse_measurements(noisy))
    assert report.max_abs_m("bending") < 1e-3


def test_toml_round_trip(tmp_path):
    cal, _r = fit_calibration(parse_measurements(_synthetic(), "synthetic.csv"))
    path = tmp_path / "cal.toml"
    save_calibration(cal, path)
    back = load_calibration(path)
    assert back.source == "synthetic.csv"
    np.testing.assert_array_equal(back.bending.length_m, cal.bending.length_m)
    np.testing.assert_array_equal(back.elongation.pressure_pa, cal.elongation.pressure_pa)
    assert back.bending.max_differential_pa == cal.bending.max_differential_pa
    import tomllib

    doc = tomllib.loads(dumps_calibration(cal))
    assert doc["format"] == "seapick.calibration/1"
    assert set(doc) >= {"bending", "elongation"}


@pytest.mark.parametrize(
    "edit, word",
    [
        (lambda t: t.replace('format = "seapick.calibration/1"', 'format = "other"'), "format"),
        (lambda t: t.replace("[elongation]", "[elongatio]"), "missing"),
        (lambda t: t + "\n[[", "not valid TOML"),
        (
            lambda t: t.replace("max_differential_pa = 100000.0", "max_differential_pa = 1e9", 1),
            "outside the calibrated",
        ),
    ],
)
def test_bad_calibration_files(edit, word):
    cal, _r = fit_calibration(parse_measurements(_synthetic()))
    with pytest.raises(CalibrationError, match=word):
        loads_calibration(edit(dumps_calibration(cal)))


def test_geometry_mismatch_is_reported():
    cal, _r = fit_calibration(parse_measurements(_synthetic()))  # rest lengths 100 and 60 mm
    with pytest.raises(CalibrationError, match="elongation reaches only"):
        cal.check_geometry(ArmGeometry())  # 60 + 0.6*100 = 120 mm < 140 mm
    g = calibrated_geometry(cal, ArmGeometry(elongation_max_m=0.115, max_chamber_strain=0.4))
    cal.check_geometry(g)
    shifted = ArmGeometry(bending_length_m=0.105)
    with pytest.raises(CalibrationError, match="bending rest length"):
        cal.check_geometry(shifted)
    assert isinstance(cal, Calibration)
