"""The Python package against the CLI: the same library, the same answers.

Run from the repository (after `pip install ./python`): `pytest python/tests`.
The CLI binary is `$UH1H_FIT_BIN`, else the one `cargo test` or `cargo build`
left in target/debug/.
"""

import json
import os
import signal
import statistics
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pyarrow as pa
import pytest

import uh1h_fit

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "flightdata" / "sample-flight.mcap"
SWEEPS = ROOT / "flightdata" / "sweep-flight.mcap"
ACCEPTED = ROOT / "fits" / "sample-flight.toml"
DERIVATIVES = ROOT / "fits" / "models" / "uh1h-longitudinal-60kt.toml"
# What differs between two runs of the same fit: the clock.
VOLATILE = {"seconds", "date", "profile", "wall_s", "cpu_s"}


# (resolved before the tests move into their folders)
CLI = Path(os.environ.get("UH1H_FIT_BIN") or ROOT / "target" / "debug" / "uh1h-fit").resolve()


def cli():
    exe = str(CLI)
    if not CLI.exists():
        pytest.skip(f"no uh1h-fit binary at {exe} (build it with `cargo build`, or set UH1H_FIT_BIN)")
    return exe


def scrub(v):
    """`v` without the fields that time a run."""
    if isinstance(v, dict):
        return {k: scrub(x) for k, x in v.items() if k not in VOLATILE}
    if isinstance(v, list):
        return [scrub(x) for x in v]
    return v


@pytest.fixture(autouse=True)
def in_tmp(tmp_path, monkeypatch):
    """Every test writes into a folder of its own (fits/, reports/)."""
    monkeypatch.chdir(tmp_path)


def test_read_gives_the_channels_as_arrow_in_the_records_units():
    rec = uh1h_fit.read(SAMPLE)
    t = rec.channels
    assert isinstance(t, pa.Table)
    assert t.column_names[0] == "time_s"
    for name in ["collective_in", "long_cyclic_in", "lat_cyclic_in", "pedal_in", "p_rad_s", "q_rad_s", "r_rad_s",
                 "phi_rad", "theta_rad", "ax_m_s2", "az_m_s2", "airspeed_m_s"]:
        assert name in t.column_names, name
        assert t.schema.field(name).type == pa.float64()
    time_s = t.column("time_s").to_pylist()
    dt = [b - a for a, b in zip(time_s, time_s[1:])]
    # one 100 Hz time base (the record's runs apart: the recorder was off between them)
    assert all(d > 0.01 - 1e-9 for d in dt), "time only goes forward"
    assert sum(abs(d - 0.01) < 1e-9 for d in dt) > 0.99 * len(dt)
    # SI on the way out: the 60 kt points fly at about 30.9 m/s, and gravity
    # reads about -9.8 m/s^2 on the vertical accelerometer in trim.
    airspeed = [v for v in t.column("airspeed_m_s").to_pylist() if v == v]
    assert 29.0 < statistics.median(v for v in airspeed if v > 20.0) < 33.0
    az = t.column("az_m_s2").to_pylist()
    assert -10.5 < az[0] < -9.0
    assert len(rec.maneuvers) == 16
    m = rec.maneuvers[0]
    assert {"name", "condition", "axis", "shape", "start_s", "end_s", "amplitude_in"} <= set(m)
    # the same objects as `inspect --json` gives
    out = subprocess.run([cli(), "inspect", str(SAMPLE), "--json"], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout)["maneuvers"] == rec.maneuvers
    assert {x["condition"] for x in rec.maneuvers} == {"hover", "60kt"}
    assert "Record" in repr(rec)


def test_the_channels_hand_over_through_the_arrow_c_stream_interface():
    rec = uh1h_fit.read(SAMPLE)
    # any consumer of the PyCapsule protocol takes it: here pyarrow again
    again = pa.table(rec.channels)
    assert again.equals(rec.channels)
    try:
        import polars as pl
    except ImportError:
        return
    df = pl.from_arrow(rec.channels)
    assert df.shape == (rec.channels.num_rows, rec.channels.num_columns)


def test_fit_equals_the_clis_fit_to_the_last_digit():
    out = subprocess.run([cli(), "fit", str(SAMPLE), "--json", "--dry-run"], capture_output=True, text=True,
                         check=True)
    expected = json.loads(out.stdout)
    got = uh1h_fit.fit(SAMPLE, write=False)
    assert got.converged
    assert set(got.coefficients) == set(expected["coefficients"])
    for name, c in expected["coefficients"].items():
        assert got.coefficients[name] == c, name  # every field, every digit
    assert scrub(got.to_dict()) == scrub(expected)
    r = got.residuals
    assert r.column_names[:2] == ["maneuver", "time_s"]
    assert "q_rad_s_model" in r.column_names and "q_rad_s_residual" in r.column_names
    assert len(set(r.column("maneuver").to_pylist())) == len(expected["maneuvers"])
    q, qm, qr = (r.column(c).to_pylist() for c in ("q_rad_s", "q_rad_s_model", "q_rad_s_residual"))
    assert all(abs(a - b - c) < 1e-12 for a, b, c in zip(q, qm, qr))


def test_a_frequency_domain_fit_equals_the_clis_and_has_the_same_shape():
    out = subprocess.run([cli(), "fit", str(SWEEPS), "--domain", "frequency", "--json", "--dry-run"],
                         capture_output=True, text=True, check=True)
    expected = json.loads(out.stdout)
    got = uh1h_fit.fit(SWEEPS, domain="frequency", write=False)
    assert isinstance(got.coefficients, dict) and got.coefficients == expected["coefficients"]
    assert scrub(got.to_dict()) == scrub(expected)
    assert got.residuals is None


def test_a_model_files_fit_equals_the_clis(tmp_path):
    out = subprocess.run([cli(), "fit", str(SAMPLE), "--model", str(DERIVATIVES), "--json", "--dry-run"],
                         capture_output=True, text=True, check=True)
    expected = json.loads(out.stdout)
    got = uh1h_fit.fit(SAMPLE, model=DERIVATIVES, write=False)
    assert got.to_dict()["model"] == str(DERIVATIVES)
    assert set(got.coefficients) == {"Xu", "Xw", "Xq", "Xlon", "Xcol", "Zu", "Zw", "Zq", "Zlon", "Zcol",
                                     "Mu", "Mw", "Mq", "Mlon", "Mcol"}
    assert scrub(got.to_dict()) == scrub(expected)
    assert "az_m_s2_residual" in got.residuals.column_names
    written = uh1h_fit.fit(SAMPLE, model=DERIVATIVES, name="derivatives", recording=False)
    assert written.fitted_set == str(Path("fits") / "models" / "derivatives.toml")
    assert "[provenance]" in (tmp_path / "fits" / "models" / "derivatives.toml").read_text()


def test_fit_writes_what_the_cli_writes(tmp_path):
    got = uh1h_fit.fit(SAMPLE, name="py", recording=False)
    assert got.fitted_set == str(Path("fits") / "py.toml")
    assert (tmp_path / "fits" / "py.toml").is_file()
    assert (tmp_path / "reports" / "py" / "report.md").is_file()
    assert (tmp_path / "reports" / "py" / "report.html").is_file()
    assert got.recording is None


def test_errors_are_exceptions_with_the_clis_cause(tmp_path):
    missing = tmp_path / "nowhere.mcap"
    out = subprocess.run([cli(), "fit", str(missing)], capture_output=True, text=True)
    assert out.returncode != 0
    line = [l for l in out.stderr.splitlines() if l.startswith("error: ")][0][len("error: "):]
    with pytest.raises(uh1h_fit.RecordError) as e:
        uh1h_fit.fit(missing)
    assert str(e.value) == line
    assert isinstance(e.value, uh1h_fit.Error)

    bad = tmp_path / "bad.toml"
    bad.write_text(ACCEPTED.read_text() + "\n[main_rotor.constants]\nR99 = 1.0\n")
    with pytest.raises(uh1h_fit.CoefficientError) as e:
        uh1h_fit.fit(SAMPLE, coeffs=bad, write=False)
    assert "bad.toml" in str(e.value)
    with pytest.raises(uh1h_fit.SpecError, match="plan.toml"):
        uh1h_fit.fit(SAMPLE, spec=ROOT / "flightdata" / "sweep-plan.toml", write=False)
    with pytest.raises(uh1h_fit.RecordError, match="no frequency sweep"):
        uh1h_fit.freq(SAMPLE, report=False)
    with pytest.raises(ValueError, match="method"):
        uh1h_fit.fit(SAMPLE, method="least-squares")
    with pytest.raises(ValueError, match="plain name"):
        uh1h_fit.fit(SAMPLE, name="../escape")
    assert not (tmp_path / "fits").exists(), "a refused fit writes nothing"


def test_simulate_flies_a_step_from_trim():
    rec = uh1h_fit.simulate("hover", steps=["long:1in@1s"], duration_s=4.0)
    t = rec.channels
    assert t.num_rows == 401
    q = t.column("q_rad_s").to_pylist()
    assert abs(q[50]) < 1e-6, "trimmed before the step"
    assert abs(max(q[100:300], key=abs)) > 0.02, "the step pitches the aircraft"
    assert rec.maneuvers and rec.maneuvers[0]["axis"] == "longitudinal"
    with pytest.raises(ValueError, match="unknown control"):
        uh1h_fit.simulate("hover", steps=["yaw:1in@1s"])


def test_freq_and_validate_as_their_verbs():
    f = uh1h_fit.freq(SWEEPS, report=False)
    out = subprocess.run([cli(), "freq", str(SWEEPS), "--json", "--no-report"], capture_output=True, text=True,
                         check=True)
    assert f.to_dict() == json.loads(out.stdout)
    assert f.responses and f.report is None
    v = uh1h_fit.validate(SAMPLE, ACCEPTED, recording=False)
    assert len(v.maneuvers) == 16
    assert v.passed == all(m["pass"] for m in v.maneuvers)
    assert Path(v.report).is_file()


def test_a_long_fit_releases_the_gil():
    ticks = 0
    done = threading.Event()

    def work():
        uh1h_fit.fit(SAMPLE, write=False)
        done.set()

    th = threading.Thread(target=work)
    th.start()
    t0 = time.monotonic()
    while not done.is_set() and time.monotonic() - t0 < 300:
        ticks += 1
        time.sleep(0.01)
    th.join()
    assert ticks > 50, f"Python ran only {ticks} times during the fit"


def test_ctrl_c_stops_a_fit_and_leaves_nothing_behind(tmp_path):
    script = textwrap.dedent(f"""
        import sys, uh1h_fit
        print("started", flush=True)
        try:
            uh1h_fit.fit({str(SAMPLE)!r}, name="cut")
        except KeyboardInterrupt:
            print("interrupted", flush=True)
            sys.exit(3)
        print("finished", flush=True)
    """)
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True, cwd=tmp_path)
    assert p.stdout.readline().strip() == "started"
    time.sleep(1.5)
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    rest, _ = p.communicate(timeout=120)
    assert p.returncode == 3, rest
    assert "interrupted" in rest
    assert time.monotonic() - t0 < 30, "stopped at the next safe point, not at the end"
    fits = tmp_path / "fits"
    assert not fits.exists() or not list(fits.iterdir()), list(fits.iterdir())
