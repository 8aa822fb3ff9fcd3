"""Wind: direction convention, shear laws, MIL-F-8785C Dryden scales and filter statistics, 1-cos gusts."""
import math

import numpy as np
import pytest

from airtwin.dynamics.wind import (
    DrydenTurbulence,
    Gust,
    MeanWind,
    WindField,
    dryden_scales,
    wind_from,
)

FT_M = 0.3048
KT_MS = 1852.0 / 3600.0


# --- direction convention ----------------------------------------------------------------------------

def test_wind_from_west_blows_east():
    wn, we = wind_from(10.0, 1.5 * math.pi)
    assert we == pytest.approx(10.0)
    assert wn == pytest.approx(0.0, abs=1e-12)


def test_wind_from_north_blows_south():
    wn, we = wind_from(7.0, 0.0)
    assert (wn, we) == pytest.approx((-7.0, 0.0))
    wn, we = wind_from(4.0, math.radians(45.0))  # from the north-east -> towards the south-west
    assert wn < 0.0 and we < 0.0 and math.hypot(wn, we) == pytest.approx(4.0)


def test_constant_mean_wind():
    mw = MeanWind(speed=12.0, from_dir=math.radians(270.0))
    for h in (0.0, 10.0, 3000.0):
        wn, we, wd = mw.ned(h)
        assert (wn, we, wd) == pytest.approx((0.0, 12.0, 0.0), abs=1e-12)
        assert mw.gradient(h) == (0.0, 0.0, 0.0)


# --- power-law shear ---------------------------------------------------------------------------------

def test_power_law_values():
    mw = MeanWind(speed=10.0, from_dir=math.pi / 2, shear="power", ref_alt=10.0, exponent=1 / 7)
    # speed(h) = 10 (h/10)^(1/7); wind from the east blows west (we < 0)
    for h, expected in ((10.0, 10.0), (100.0, 10.0 * 10.0 ** (1 / 7)), (640.0, 10.0 * 64.0 ** (1 / 7))):
        wn, we, wd = mw.ned(h)
        assert wn == pytest.approx(0.0, abs=1e-12)
        assert we == pytest.approx(-expected, rel=1e-12)
        assert wd == 0.0
    # clamped at 1 m: the law never reaches zero speed on the ground
    assert mw.ned(0.0)[1] == pytest.approx(-10.0 * 0.1 ** (1 / 7), rel=1e-12)
    assert mw.ned(-3.0) == mw.ned(1.0)


@pytest.mark.parametrize("h", [2.0, 10.0, 55.0, 400.0])
def test_power_law_gradient_vs_central_difference(h):
    mw = MeanWind(speed=8.0, from_dir=math.radians(200.0), shear="power", ref_alt=10.0, exponent=0.2)
    d = 1e-4 * h
    num = [(a - b) / (2 * d) for a, b in zip(mw.ned(h + d), mw.ned(h - d))]
    assert mw.gradient(h) == pytest.approx(num, rel=1e-6, abs=1e-12)
    assert mw.gradient(h)[2] == 0.0


def test_power_law_gradient_zero_below_clamp():
    mw = MeanWind(speed=8.0, shear="power")
    assert mw.gradient(0.5) == (0.0, 0.0, 0.0)


# --- table shear -------------------------------------------------------------------------------------

TABLE = MeanWind(shear="table", table_alt=(0.0, 100.0, 300.0), table_speed=(5.0, 10.0, 10.0),
                 table_from_dir=(0.0, 0.0, math.pi / 2))
# rows as NED components: (-5, 0), (-10, 0), (0, -10)


def test_table_interpolates_components():
    assert TABLE.ned(50.0) == pytest.approx((-7.5, 0.0, 0.0), abs=1e-12)
    assert TABLE.ned(100.0) == pytest.approx((-10.0, 0.0, 0.0), abs=1e-12)
    # half-way through the veer from north to east: components halve (speed 7.07, not 10)
    assert TABLE.ned(200.0) == pytest.approx((-5.0, -5.0, 0.0), abs=1e-12)
    assert TABLE.ned(250.0) == pytest.approx((-2.5, -7.5, 0.0), abs=1e-12)


def test_table_held_beyond_ends():
    assert TABLE.ned(-20.0) == pytest.approx((-5.0, 0.0, 0.0), abs=1e-12)
    assert TABLE.ned(5000.0) == pytest.approx((0.0, -10.0, 0.0), abs=1e-12)
    assert TABLE.gradient(-20.0) == (0.0, 0.0, 0.0)
    assert TABLE.gradient(5000.0) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("h, expected", [(50.0, (-0.05, 0.0)), (200.0, (0.05, -0.05)), (280.0, (0.05, -0.05))])
def test_table_gradient(h, expected):
    g = TABLE.gradient(h)
    assert g[:2] == pytest.approx(expected, abs=1e-12)
    d = 0.5
    num = [(a - b) / (2 * d) for a, b in zip(TABLE.ned(h + d), TABLE.ned(h - d))]
    assert g == pytest.approx(num, abs=1e-9)


def test_table_accepts_lists_and_stays_hashable():
    mw = MeanWind(shear="table", table_alt=[0, 50], table_speed=[1, 2], table_from_dir=[0, 0])
    assert mw.table_alt == (0.0, 50.0)
    hash(mw)


@pytest.mark.parametrize("kwargs, field", [
    (dict(table_alt=(0.0, 100.0), table_speed=(5.0,), table_from_dir=(0.0, 0.0)), "table_speed"),
    (dict(table_alt=(0.0, 100.0), table_speed=(5.0, 6.0), table_from_dir=(0.0,)), "table_from_dir"),
    (dict(table_alt=(0.0,), table_speed=(5.0,), table_from_dir=(0.0,)), "table_alt"),
    (dict(table_alt=(), table_speed=(), table_from_dir=()), "table_alt"),
    (dict(table_alt=(0.0, 100.0, 100.0), table_speed=(1.0, 2.0, 3.0), table_from_dir=(0.0,) * 3), "table_alt"),
    (dict(table_alt=(0.0, 200.0, 100.0), table_speed=(1.0, 2.0, 3.0), table_from_dir=(0.0,) * 3), "table_alt"),
    (dict(table_alt=(0.0, 100.0), table_speed=(1.0, -2.0), table_from_dir=(0.0, 0.0)), "table_speed"),
    (dict(table_alt=(0.0, math.nan), table_speed=(1.0, 2.0), table_from_dir=(0.0, 0.0)), "table_alt"),
])
def test_table_validation(kwargs, field):
    with pytest.raises(ValueError, match=field):
        MeanWind(shear="table", **kwargs)


def test_mean_wind_validation():
    with pytest.raises(ValueError, match="shear"):
        MeanWind(shear="log")
    with pytest.raises(ValueError, match="table_alt"):
        MeanWind(shear="none", table_alt=(0.0, 1.0), table_speed=(1.0, 1.0), table_from_dir=(0.0, 0.0))
    with pytest.raises(ValueError, match="ref_alt"):
        MeanWind(shear="power", ref_alt=0.0)
    with pytest.raises(ValueError, match="speed"):
        MeanWind(speed=-1.0)
    for mw in (TABLE, MeanWind(speed=3.0, shear="power")):
        with pytest.raises(ValueError, match="alt_agl"):
            mw.ned(math.nan)
        with pytest.raises(ValueError, match="alt_agl"):
            mw.gradient(math.nan)


# --- Dryden scales (MIL-F-8785C as in JSBSim) ---------------------------------------------------------

def test_scales_low_altitude_500ft_moderate():
    sig, L = dryden_scales(500.0 * FT_M, "moderate")
    d = 0.177 + 0.000823 * 500.0          # 0.5885
    sigma_w = 0.1 * 30.0 * KT_MS          # 0.1 W20 = 3 kt = 1.5433 m/s
    sigma_u = sigma_w / d ** 0.4          # 1.5433 / 0.80891
    L_u = 500.0 / d ** 1.2 * FT_M         # 944.6 ft
    assert sig == pytest.approx((sigma_u, sigma_u, sigma_w), rel=1e-12)
    assert L == pytest.approx((L_u, L_u, 500.0 * FT_M), rel=1e-12)
    # independent hand values
    assert sig == pytest.approx((1.9079, 1.9079, 1.5433), rel=2e-4)
    assert L == pytest.approx((287.93, 287.93, 152.40), rel=2e-4)


def test_scales_high_altitude_5000ft_moderate():
    sig, L = dryden_scales(5000.0 * FT_M, "moderate")
    # between the 3750 ft (10.6 ft/s) and 7500 ft (10.1 ft/s) columns
    s = (10.6 + (5000.0 - 3750.0) / (7500.0 - 3750.0) * (10.1 - 10.6)) * FT_M   # 10.4333 ft/s
    assert sig == pytest.approx((s, s, s), rel=1e-12)
    assert sig[0] == pytest.approx(3.18008, rel=1e-5)
    assert L == pytest.approx((1750.0 * FT_M,) * 3, rel=1e-12)


def test_scales_transition_1500ft_is_midpoint():
    sig, L = dryden_scales(1500.0 * FT_M, "moderate")
    s_1000 = 0.1 * 30.0 * KT_MS                                              # low-altitude model, d = 1
    s_2000 = (9.6 + (2000.0 - 1750.0) / (3750.0 - 1750.0) * (10.6 - 9.6)) * FT_M   # 9.725 ft/s
    s = 0.5 * (s_1000 + s_2000)
    assert sig == pytest.approx((s, s, s), rel=1e-12)
    assert sig[0] == pytest.approx(2.25376, rel=1e-5)
    assert L == pytest.approx((0.5 * (1000.0 + 1750.0) * FT_M,) * 3, rel=1e-12)   # 1375 ft


@pytest.mark.parametrize("intensity", ["light", "moderate", "severe"])
def test_scales_continuous_at_model_joins(intensity):
    for h_ft in (1000.0, 2000.0):
        lo = dryden_scales((h_ft - 1e-6) * FT_M, intensity)
        hi = dryden_scales((h_ft + 1e-6) * FT_M, intensity)
        assert lo[0] == pytest.approx(hi[0], rel=1e-6)
        assert lo[1] == pytest.approx(hi[1], rel=1e-6)


def test_scales_w20_per_intensity_and_table_ends():
    for intensity, w20 in (("light", 15.0), ("moderate", 30.0), ("severe", 45.0)):
        assert dryden_scales(200.0 * FT_M, intensity)[0][2] == pytest.approx(0.1 * w20 * KT_MS, rel=1e-12)
    # above the last column (35 kft) the table is held constant
    assert dryden_scales(40000.0 * FT_M, "severe")[0][0] == pytest.approx(16.0 * FT_M, rel=1e-12)
    assert dryden_scales(15000.0 * FT_M, "light")[0][0] == pytest.approx(4.6 * FT_M, rel=1e-12)


def test_scales_clamped_near_ground():
    for h in (0.0, -5.0, 1.0):
        sig, L = dryden_scales(h, "moderate")
        assert L[2] == pytest.approx(10.0 * FT_M, rel=1e-12)
        assert min(L) > 0.0
        assert sig == dryden_scales(10.0 * FT_M, "moderate")[0]


def test_scales_none_and_validation():
    sig, L = dryden_scales(300.0, "none")
    assert sig == (0.0, 0.0, 0.0)
    assert min(L) > 0.0
    with pytest.raises(ValueError, match="moderate"):
        dryden_scales(300.0, "extreme")
    with pytest.raises(ValueError):
        dryden_scales(math.nan, "light")


# --- Dryden filters: statistics -----------------------------------------------------------------------
# The filters are discretised exactly, so statistics do not depend on dt; the runs below use dt = T/20
# (T = L_u / V) to cover many correlation times cheaply. Each run is 4 seeds x 25000 steps = 5000 T.
# For a process with autocorrelation rho(tau) the relative standard deviation of the sample variance over
# a record D is sqrt(2 int rho^2 dtau / D): u (rho = e^-s) sqrt(2/5000) = 2.0 %, v and w
# (rho = e^-s (1 - s/2), int rho^2 = 0.625 T) 1.6 %, so the 10 % tolerance is at least 5 sigma.
# The lag-T autocorrelation estimate of u has a standard deviation sqrt((1 - 3 e^-2) T / D) = 0.011
# (Bartlett), and a similar one for v and w: a 0.05 tolerance is about 4.5 sigma.

V_STAT = 55.0
STEPS_PER_T = 20
N_STEPS = 25000
SEEDS = (11, 22, 33, 44)


def _run(alt, intensity="moderate"):
    (_, _, _), (L_u, _, _) = dryden_scales(alt, intensity)
    dt = L_u / V_STAT / STEPS_PER_T
    runs = []
    for seed in SEEDS:
        turb = DrydenTurbulence(intensity, seed=seed, dt=dt)
        out = np.empty((N_STEPS, 3))
        for k in range(N_STEPS):
            turb.step(alt, V_STAT)
            out[k] = turb.body_components()
        runs.append(out)
    return dt, runs


@pytest.fixture(scope="module", params=[300.0, 1500.0], ids=["300m", "1500m"])
def stat_run(request):
    alt = request.param
    dt, runs = _run(alt)
    return alt, dt, runs


def test_variance_matches_sigma(stat_run):
    alt, _, runs = stat_run
    sig, _ = dryden_scales(alt, "moderate")
    # the process has zero mean by construction, so use the raw second moment
    var = np.mean([np.mean(r ** 2, axis=0) for r in runs], axis=0)
    for i in range(3):
        assert var[i] == pytest.approx(sig[i] ** 2, rel=0.10), f"component {'uvw'[i]}"


def test_autocorrelation_at_one_scale_length(stat_run):
    alt, dt, runs = stat_run
    _, L = dryden_scales(alt, "moderate")
    for i in range(3):
        lag = round(L[i] / V_STAT / dt)          # L_u/V is exactly STEPS_PER_T steps; L_w may differ
        s = lag * dt * V_STAT / L[i]
        expected = math.exp(-s) if i == 0 else math.exp(-s) * (1.0 - 0.5 * s)
        num = sum(np.dot(r[:-lag, i], r[lag:, i]) for r in runs)
        den = sum(np.dot(r[:, i], r[:, i]) for r in runs) * (N_STEPS - lag) / N_STEPS
        assert num / den == pytest.approx(expected, abs=0.05), f"component {'uvw'[i]}"
    # and for u this is the textbook value
    assert round(L[0] / V_STAT / dt) == STEPS_PER_T


def test_statistics_near_ground_with_hot_loop_step():
    # 3 m above ground L_w = 10 ft: at V = 55 m/s and dt = 0.01 s V dt / L_w = 0.18, where an
    # Euler-Maruyama step would inflate the variance by ~1/(1 - V dt / (2 L)) - 1 = 10 %.
    # 4 seeds x 20000 steps = 14400 T_w: relative std sqrt(1.25 / 14400) = 0.9 %, so 5 % is > 5 sigma.
    alt, dt, n = 3.0, 0.01, 20000
    sig, L = dryden_scales(alt, "severe")
    acc = 0.0
    for seed in SEEDS:
        turb = DrydenTurbulence("severe", seed=seed, dt=dt)
        w = np.empty(n)
        for k in range(n):
            turb.step(alt, V_STAT)
            w[k] = turb.body_components()[2]
        acc += np.mean(w ** 2)
    assert acc / len(SEEDS) == pytest.approx(sig[2] ** 2, rel=0.05)


# --- Dryden filters: determinism, axes, edge cases ----------------------------------------------------

def _sequence(seed, n=5000):
    # more steps than one 4096-row noise block, with changing altitude and airspeed
    turb = DrydenTurbulence("light", seed=seed, dt=0.01)
    out = []
    for k in range(n):
        turb.step(100.0 + 0.5 * k, 40.0 + 0.001 * k)
        out.append(turb.body_components())
    return out


def test_same_seed_same_sequence_different_seed_differs():
    a, b, c = _sequence(5), _sequence(5), _sequence(6)
    assert a == b
    assert all(x != y for x, y in zip(a[:100], c[:100]))


def test_zero_before_first_step_and_returns_floats():
    turb = DrydenTurbulence("moderate", seed=1, dt=0.01)
    assert turb.body_components() == (0.0, 0.0, 0.0)
    turb.step(300.0, 55.0)
    assert all(type(x) is float for x in turb.body_components())
    assert all(type(x) is float for x in turb.ned(0.3))


def test_intensity_none_is_zero():
    turb = DrydenTurbulence("none", seed=3, dt=0.01)
    for _ in range(100):
        turb.step(300.0, 55.0)
        assert turb.body_components() == (0.0, 0.0, 0.0)
        assert turb.ned(1.0) == (0.0, 0.0, 0.0)
    mw = MeanWind(speed=5.0, from_dir=1.0)
    wf = WindField(mw, turb)
    wf.step(300.0, 55.0)
    assert wf.ned(0.0, 300.0, 0.5) == mw.ned(300.0)


def test_turbulence_axes_rotation():
    turb = DrydenTurbulence("severe", seed=9, dt=0.01)
    for _ in range(50):
        turb.step(500.0, 60.0)
    u, v, w = turb.body_components()
    assert turb.ned(0.0) == pytest.approx((u, v, w), abs=1e-12)
    # flying east: u points east, "right" (v) points south
    assert turb.ned(math.pi / 2) == pytest.approx((-v, u, w), abs=1e-12)
    wn, we, wd = turb.ned(1.234)
    assert math.hypot(wn, we) == pytest.approx(math.hypot(u, v), rel=1e-12)


def test_low_airspeed_clamped():
    turb = DrydenTurbulence("moderate", seed=2, dt=0.01)
    for V in (0.0, -5.0, 0.5):
        turb.step(300.0, V)
        assert all(math.isfinite(x) for x in turb.body_components())


def test_turbulence_validation():
    with pytest.raises(ValueError, match="light"):
        DrydenTurbulence("strong", seed=1, dt=0.01)
    with pytest.raises(ValueError, match="dt"):
        DrydenTurbulence("light", seed=1, dt=0.0)


# --- gusts and the total field ------------------------------------------------------------------------

def test_gust_shape():
    g = Gust(t_start=10.0, duration=4.0, amplitude=(1.0, -2.0, 3.0))
    assert g.ned(12.0) == pytest.approx((1.0, -2.0, 3.0), rel=1e-12)     # peak at the midpoint
    assert g.ned(11.0) == pytest.approx((0.5, -1.0, 1.5), rel=1e-12)     # A/2 (1 - cos(pi/2))
    for t in (0.0, 9.999, 14.001, 100.0):
        assert g.ned(t) == (0.0, 0.0, 0.0)
    for t in (10.0, 14.0):
        assert g.ned(t) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    assert g.ned(10.7) == pytest.approx(g.ned(13.3), abs=1e-12)


def test_gust_validation():
    with pytest.raises(ValueError, match="duration"):
        Gust(0.0, 0.0, (1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="duration"):
        Gust(0.0, -1.0, (1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="amplitude"):
        Gust(0.0, 1.0, (1.0, 0.0))


def test_wind_field_sums_components():
    mw = MeanWind(speed=6.0, from_dir=math.radians(250.0), shear="power")
    gusts = [Gust(1.0, 2.0, (0.0, 0.0, 4.0)), Gust(1.5, 1.0, (2.0, 0.0, 0.0))]
    wf = WindField(mw, DrydenTurbulence("moderate", seed=4, dt=0.01), gusts)
    ref = DrydenTurbulence("moderate", seed=4, dt=0.01)
    for k in range(300):
        t, h, psi = 0.01 * k, 200.0 + k, 0.3
        wf.step(h, 50.0)
        ref.step(h, 50.0)
        expected = np.add(np.add(mw.ned(h), ref.ned(psi)), np.sum([g.ned(t) for g in gusts], axis=0))
        assert wf.ned(t, h, psi) == pytest.approx(tuple(expected), abs=1e-12)
        assert wf.unsteady_ned(t, psi) == pytest.approx(tuple(np.subtract(expected, mw.ned(h))), abs=1e-12)
    assert wf.mean_gradient(50.0) == mw.gradient(50.0)


def test_wind_field_without_turbulence():
    mw = MeanWind(speed=3.0)
    wf = WindField(mw)
    wf.step(100.0, 50.0)
    assert wf.ned(5.0, 100.0, 0.0) == mw.ned(100.0)
