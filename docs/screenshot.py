"""Screenshot a fit's Rerun recording for the README (not part of the tool or CI).

    pip install rerun-sdk==0.36.3            # the viewer, same version as the crate
    apt-get install -y mesa-vulkan-drivers    # software Vulkan for a headless viewer
    cargo run -- flightdata/sample-flight.mcap
    python3 docs/screenshot.py reports/sample-flight-fit/fit.rrd docs/rerun-fit.png

Lays out the first maneuver (the 60 kt longitudinal step) zoomed in: pitch rate
and attitude, roll rate and normal specific force beside the 3-D view (at the
time cursor, the maneuver's start), and has the viewer save a picture.
"""

import os
import subprocess
import sys
import tempfile

import rerun.blueprint as rrb

rrd, png = sys.argv[1], sys.argv[2]
start, end = 3603.0, 3616.0  # m01-60kt-longitudinal-step: input at 3604.01 s
window = rrb.VisibleTimeRange(
    "flight_time",
    start=rrb.TimeRangeBoundary.absolute(seconds=start),
    end=rrb.TimeRangeBoundary.absolute(seconds=end),
)
series = [
    rrb.TimeSeriesView(origin=f"/responses/{ch}", name=label, time_ranges=[window])
    for ch, label in [
        ("q_rad_s", "pitch rate q (deg/s)"),
        ("theta_rad", "pitch attitude theta (deg)"),
        ("p_rad_s", "roll rate p (deg/s)"),
        ("az_m_s2", "specific force az (m/s^2)"),
    ]
]
blueprint = rrb.Blueprint(
    rrb.Horizontal(
        rrb.Grid(*series, grid_columns=2),
        rrb.Spatial3DView(origin="/world", name="fitted model (blue), recorded attitude (gray)"),
        column_shares=[3, 2],
    ),
    rrb.TimePanel(timeline="flight_time", state="collapsed"),
    collapse_panels=True,
)
with tempfile.TemporaryDirectory() as d:
    rbl = os.path.join(d, "layout.rbl")
    blueprint.save("uh1h-fit", rbl)
    env = dict(os.environ, RUST_LOG="error", XDG_CONFIG_HOME=d)
    subprocess.run(
        ["rerun", rbl, rrd, "--bind", "127.0.0.1", "--headless", "--window-size", "1400x800", "--screenshot-to", png],
        env=env,
        check=True,
        stdout=subprocess.DEVNULL,
    )
try:  # halve the HiDPI picture for the README
    from PIL import Image

    im = Image.open(png)
    im.resize((im.width // 2, im.height // 2), Image.LANCZOS).save(png, optimize=True)
except ImportError:
    pass
print(f"wrote {png}")
