"""The Python package's speed against the CLI's, in one run on one machine:
the default fit of the sample record (the CLI's `fit --dry-run --json`
process against `uh1h_fit.fit(write=False)`, best of three each), and the
read of one hour of 100 Hz data (a simulated hour written as MCAP).

    python python/benches/speed.py [--cli target/debug/uh1h-fit]
"""

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import uh1h_fit

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "flightdata" / "sample-flight.mcap"


def best(f, n=3):
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


CHANNELS = ["collective_in", "long_cyclic_in", "lat_cyclic_in", "pedal_in", "p_rad_s", "q_rad_s", "r_rad_s",
            "phi_rad", "theta_rad", "psi_rad", "ax_m_s2", "ay_m_s2", "az_m_s2", "airspeed_m_s", "altitude_m",
            "climb_rate_m_s", "u_m_s", "v_m_s", "w_m_s"]
BASE = {"collective_in": 4.0, "az_m_s2": -9.8, "airspeed_m_s": 30.0, "altitude_m": 300.0}


def write_hour(path):
    """One hour of every channel at 100 Hz in the record convention (as
    `cargo bench --bench analyses -- --ingest` writes it): small sines about a
    trim."""
    import numpy as np
    import pyarrow as pa
    import pyarrow.csv as pacsv

    t = np.round(1000.0 + np.arange(360_000) * 0.01, 2)
    cols = {"time_s": t}
    for k, c in enumerate(CHANNELS):
        # (to the sixth decimal, as a recorder writes them)
        cols[c] = np.round(BASE.get(c, 0.0) + 0.05 * np.sin(0.3 * t + k) + 0.01 * np.sin(7.1 * t + 2 * k), 6)
    pacsv.write_csv(pa.table(cols), path, pacsv.WriteOptions(quoting_style="none"))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cli", default=str(ROOT / "target" / "debug" / "uh1h-fit"))
    args = ap.parse_args()
    cli_s = best(lambda: subprocess.run([args.cli, "fit", str(SAMPLE), "--dry-run", "--json"], check=True,
                                        capture_output=True))
    py_s = best(lambda: uh1h_fit.fit(SAMPLE, write=False))
    print(f"fit of the sample record:  CLI {cli_s:.2f} s   Python {py_s:.2f} s   ({100 * (py_s / cli_s - 1):+.1f} %; target within +5 %)")
    with tempfile.TemporaryDirectory() as d:
        hour = Path(d) / "hour.csv"
        write_hour(hour)
        read_s = best(lambda: uh1h_fit.read(hour))
        rec = uh1h_fit.read(hour)
        n, m = rec.channels.num_rows, rec.channels.num_columns
    print(f"read of one hour at 100 Hz ({n} samples x {m} columns, CSV), channels as Arrow:  {read_s:.2f} s   "
          f"(target under 2 s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
