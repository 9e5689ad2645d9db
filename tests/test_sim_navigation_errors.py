"""Navigation errors: per-signal noise, bias, Gauss-Markov error, quantisation and delay, seeded."""

import csv
import json
import math
import subprocess
import sys

import pytest

from autopilot.core.params import STATE_NAMES, ConfigError
from autopilot.sim.harness import NAV_COLUMNS, run_scenario
from autopilot.sim.navigation_errors import DEFAULT_MODEL_PATH, NavErrorModel, NavigationErrors, load_model


def model(**signals):
    return NavErrorModel.from_dict({"signals": signals})


def series(errors, n, true=lambda k: (0.0,) * 10, dt=0.01):
    errors.reset(dt)
    return [errors.measure(true(k)) for k in range(n)]


def column(rows, name):
    i = STATE_NAMES.index(name)
    return [r[i] for r in rows]


def mean_std(xs):
    m = sum(xs) / len(xs)
    return m, math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1))


def test_noise_and_bias_have_the_stated_statistics():
    rows = series(NavigationErrors(model(x={"noise": 0.02, "bias": -0.1}, r={"noise": 1e-3}), seed=7), 20000)
    m, s = mean_std(column(rows, "x"))
    assert m == pytest.approx(-0.1, abs=0.02 * 4 / math.sqrt(20000)) and s == pytest.approx(0.02, rel=0.03)
    assert mean_std(column(rows, "r"))[1] == pytest.approx(1e-3, rel=0.03)
    assert set(column(rows, "y")) == {0.0}  # a signal without errors is passed through exactly


def test_gauss_markov_error_is_correlated_with_its_time_constant():
    dt, tau, n = 0.01, 0.5, 40000
    rows = series(NavigationErrors(model(psi={"markov_std": 0.01, "markov_time_s": tau})), n, dt=dt)
    e = column(rows, "psi")
    m, s = mean_std(e)
    assert s == pytest.approx(0.01, rel=0.1)
    lag = 10
    rho = sum((a - m) * (b - m) for a, b in zip(e, e[lag:])) / ((n - lag) * s * s)
    assert rho == pytest.approx(math.exp(-lag * dt / tau), abs=0.05)


def test_delay_and_quantisation():
    ramp = lambda k: (0.013 * k,) + (0.0,) * 9  # noqa: E731
    rows = series(NavigationErrors(model(x={"delay_s": 0.05, "quantum": 0.01})), 50, true=ramp)
    x = column(rows, "x")
    for k in range(5, 50):
        assert x[k] == pytest.approx(0.01 * round(0.013 * (k - 5) / 0.01), abs=1e-12)
    assert x[:5] == [0.0] * 5  # before the first delayed sample: the first one
    assert all(abs(v / 0.01 - round(v / 0.01)) < 1e-9 for v in x)


def test_same_seed_same_errors_whatever_else_the_model_has():
    a = series(NavigationErrors(model(x={"noise": 0.1}), seed=3), 500)
    again = series(NavigationErrors(model(x={"noise": 0.1}), seed=3), 500)
    more = series(NavigationErrors(model(x={"noise": 0.1}, q={"noise": 0.01, "markov_std": 1, "markov_time_s": 3}),
                                   seed=3), 500)
    other = series(NavigationErrors(model(x={"noise": 0.1}), seed=4), 500)
    assert a == again
    assert column(a, "x") == column(more, "x")  # the draws per tick do not depend on the model
    assert column(a, "x") != column(other, "x")
    errors = NavigationErrors(model(x={"noise": 0.1}), seed=3)
    series(errors, 100)
    assert series(errors, 500) == a  # reset starts over


def test_default_model_loads_and_covers_every_signal():
    m = load_model("default")
    assert m.name == "default" and len(m.signals) == 10
    assert all(s.noise > 0 for s in m.signals)
    assert load_model("off") is None
    assert DEFAULT_MODEL_PATH.read_text().count("#") > 20  # the reasons are in the file


@pytest.mark.parametrize("data, key", [
    ({"signals": {"speed": {"noise": 1}}}, "signals.speed"),
    ({"signals": {"x": {"nosie": 1}}}, "signals.x.nosie"),
    ({"signals": {"x": {"noise": -1}}}, "signals.x.noise"),
    ({"signals": {"x": {"markov_std": 1}}}, "signals.x.markov_time_s"),
    ({"signals": {"x": {"delay_s": "1"}}}, "signals.x.delay_s"),
    ({"x": {}}, "one key"),
])
def test_bad_models_are_refused_naming_the_key(data, key):
    with pytest.raises(ConfigError, match=key):
        NavErrorModel.from_dict(data)


def test_the_controller_flies_the_nav_solution_and_the_figures_use_the_truth():
    nav = NavigationErrors(model(z={"bias": 0.5}), seed=1)
    res = run_scenario("line", duration=80.0, nav_errors=nav, record_estimates=False)
    clean = run_scenario("line", duration=80.0, record_estimates=False)
    # the controller holds the nav depth on the reference, so the true depth sits 0.5 m above it
    assert res.summary["steady_error_m"] == pytest.approx(clean.summary["steady_error_m"] + 0.5, abs=0.03)
    assert res.summary["nav_position_error_rms_m"] == pytest.approx(0.5, abs=1e-9)
    assert all(n[2] == pytest.approx(s[2] + 0.5) for n, s in zip(res.navs, res.states))
    assert res.summary["nav_noise"] == {"model": "custom", "seed": 1} and clean.summary["nav_noise"] is None


def test_cli_nav_noise_writes_the_nav_columns(tmp_path):
    def run(*extra):
        out = tmp_path / str(len(list(tmp_path.iterdir())))
        p = subprocess.run([sys.executable, "-m", "autopilot.sim.cli", "run", "--scenario", "line", "--plant",
                            "python", "--duration", "2", "--no-plot", "--out", str(out), *extra],
                           capture_output=True, text=True, timeout=120)
        return p, out

    p, out = run("--nav-noise", "default", "--nav-seed", "5")
    assert p.returncode == 0, p.stderr
    with open(out / "timeseries.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0])[-10:] == NAV_COLUMNS
    assert all(r["x"] != r["x_nav"] for r in rows[1:])
    assert json.loads((out / "summary.json").read_text())["nav_noise"] == {"model": "default", "seed": 5}
    p2, out2 = run("--nav-noise", "default", "--nav-seed", "5")
    assert (out2 / "timeseries.csv").read_bytes() == (out / "timeseries.csv").read_bytes()  # deterministic
    p, out = run()
    with open(out / "timeseries.csv") as fh:
        assert "x_nav" not in fh.readline()
    p, _ = run("--nav-noise", "loud")
    assert p.returncode == 2 and "--nav-noise" in p.stderr
