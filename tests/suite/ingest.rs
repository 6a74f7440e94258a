//! Flight records in: round trips, fixtures from the official writers, every
//! defect as a clean error, and maneuver detection against the flown plan.

use std::path::Path;

use uh1h_fit::ingest::{ChannelMap, Format, IngestError, IngestOptions, read_bytes, read_file};
use uh1h_fit::record::FlightRecord;
use uh1h_fit::record::channels::Channel;
use uh1h_fit::record::export::{TopicStream, to_csv, to_mcap};
use uh1h_fit::record::maneuver::{Shape, detect};
use uh1h_fit::state::Axis;
use uh1h_fit::synth::{Kind, Plan, SENSORS, SynthOptions, Synthesis, generate};
use uh1h_fit::turbulence::Level;

use crate::common::baseline;

fn fixture(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(name)
}

fn small_plan() -> Plan {
    let text = uh1h_fit::synth::plan::DEFAULT_PLAN;
    let mut plan = Plan::from_toml_str(text, "default").unwrap();
    // One hover step and one 60 kt 3-2-1-1: enough for the round trips.
    plan.maneuver = vec![plan.maneuver[6].clone(), plan.maneuver[13].clone()];
    plan
}

fn synth(plan: &Plan, seed: u64, clean: bool, markers: bool) -> Synthesis {
    generate(&baseline(), plan, &SynthOptions { markers, clean, ..SynthOptions::new(seed) }).unwrap()
}

fn ingest_mcap(s: &Synthesis) -> FlightRecord {
    let bytes = to_mcap(&s.streams, &s.metadata, &s.markers).unwrap();
    read_bytes(bytes, Format::Mcap, "synth.mcap", &IngestOptions::default()).unwrap()
}

/// A record flown at a density altitude says so, in the metadata the fit
/// rescales its density-proportional constants by, and flies in thinner air:
/// its hover trim takes more collective than at sea level.
#[test]
fn a_record_flown_at_altitude_says_so_and_flies_in_thinner_air() {
    let plan = small_plan();
    let fly = |ft: f64| {
        let opts = SynthOptions { clean: true, density_altitude_ft: ft, ..SynthOptions::new(5) };
        ingest_mcap(&generate(&baseline(), &plan, &opts).unwrap())
    };
    let (low, high) = (fly(0.0), fly(5000.0));
    assert_eq!(low.metadata.density_altitude_ft, None);
    assert_eq!(high.metadata.density_altitude_ft, Some(5000.0));
    // (the hover step's trim, its first second)
    let trim = |r: &FlightRecord| {
        let c = r.channel(Channel::CollectiveIn).unwrap();
        let run = &r.runs[0];
        c[run.start..run.start + 100].iter().sum::<f64>() / 100.0
    };
    assert!(
        trim(&high) > trim(&low) + 0.1,
        "hover collective {:.3} in at 5000 ft, {:.3} in at sea level",
        trim(&high),
        trim(&low)
    );
}

#[test]
fn synth_to_mcap_to_ingest_returns_the_flight_within_the_written_noise() {
    let plan = small_plan();
    let clean = ingest_mcap(&synth(&plan, 5, true, false));
    let noisy = ingest_mcap(&synth(&plan, 5, false, false));
    assert_eq!(clean.runs.len(), 2);
    assert_eq!(noisy.runs.len(), 2);
    // Grids sit on multiples of the period: pair the samples by grid index.
    let index = |r: &FlightRecord| -> std::collections::BTreeMap<i64, usize> {
        r.t_s.iter().enumerate().map(|(i, t)| ((t / r.dt_s).round() as i64, i)).collect()
    };
    let (ic, inn) = (index(&clean), index(&noisy));
    let pairs: Vec<(usize, usize)> = ic.iter().filter_map(|(k, i)| inn.get(k).map(|j| (*i, *j))).collect();
    assert!(pairs.len() > 3000, "{} common grid points", pairs.len());
    for sensor in SENSORS {
        for &(ch, sigma, bias_bound) in sensor.noise {
            let a = clean.channel(ch).unwrap();
            let b = noisy.channel(ch).unwrap();
            let d: Vec<f64> = pairs
                .iter()
                .map(|&(i, j)| (a[i], b[j]))
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .map(|(x, y)| (y - x) * ch.record_per_model())
                .collect();
            assert!(d.len() > 1000, "{ch}: {} common samples", d.len());
            let n = d.len() as f64;
            let mean = d.iter().sum::<f64>() / n;
            let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
            // Heading is compared unwrapped; every channel carries its bias and noise.
            assert!(
                mean.abs() <= bias_bound + 4.0 * sigma / n.sqrt() + 1e-9,
                "{ch}: mean difference {mean} > bias bound {bias_bound}"
            );
            assert!(sd > 0.55 * sigma && sd < 1.3 * sigma, "{ch}: scatter {sd} vs written noise {sigma}");
            // The reader's own estimate of the sensor's noise, from its samples
            // as read (the resampled grid reads the 50 Hz controls ~30 % low).
            let p = &noisy.provenance.channels[&ch];
            let (est, se) = (p.noise_sigma * ch.record_per_model(), p.noise_sigma_std_error * ch.record_per_model());
            assert!(
                (est - sigma).abs() < 4.0 * se + 0.03 * sigma && se < 0.1 * sigma,
                "{ch}: noise {est} ± {se} read, {sigma} written"
            );
        }
    }
}

#[test]
fn the_same_flight_as_mcap_and_as_csv_ingests_to_the_same_record() {
    let s = synth(&small_plan(), 9, false, true);
    let mcap = to_mcap(&s.streams, &s.metadata, &s.markers).unwrap();
    let csv = to_csv(&s.streams, &s.metadata, &s.markers).unwrap().into_bytes();
    let a = read_bytes(mcap, Format::Mcap, "f.mcap", &IngestOptions::default()).unwrap();
    let b = read_bytes(csv, Format::Csv, "f.csv", &IngestOptions::default()).unwrap();
    assert_eq!(a.t_s, b.t_s);
    assert_eq!(a.runs, b.runs);
    assert_eq!(a.metadata, b.metadata);
    assert_eq!(a.markers, b.markers);
    assert_eq!(a.channels.keys().collect::<Vec<_>>(), b.channels.keys().collect::<Vec<_>>());
    for (ch, va) in &a.channels {
        let vb = &b.channels[ch];
        for (i, (x, y)) in va.iter().zip(vb).enumerate() {
            assert!(x == y || (x.is_nan() && y.is_nan()), "{ch} sample {i}: {x} vs {y}");
        }
    }
}

/// The flight of tests/fixtures/make_fixtures.py, written by this tool.
fn python_flight_streams() -> (Vec<TopicStream>, Vec<(String, String)>, Vec<uh1h_fit::record::ManeuverMarker>) {
    const T0_NS: u64 = 5_000_000_000_000;
    let wrap = |a: f64| (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    let value = |ch: Channel, t: f64| -> f64 {
        let step = if t >= 1.0 { 1.0 } else { 0.0 };
        match ch {
            Channel::CollectiveIn => 3.9 + 0.01 * (3.0 * t).sin(),
            Channel::LongCyclicIn => -0.05 + 0.02 * (2.0 * t).sin(),
            Channel::LatCyclicIn => -0.03 + step,
            Channel::PedalIn => -0.11 + 0.01 * t.cos(),
            Channel::P => {
                if step > 0.0 {
                    0.15 * step * (1.0 - (-(t - 1.0) * 3.0).exp())
                } else {
                    0.001 * t
                }
            }
            Channel::Q => 0.02 * (1.5 * t).sin(),
            Channel::R => -0.01 * (0.7 * t).sin(),
            Channel::Phi => 0.05 * t.sin(),
            Channel::Theta => 0.079 + 0.01 * t.cos(),
            Channel::Psi => wrap(3.1 + 0.05 * t),
            Channel::Ax => 0.2 * t.sin(),
            Channel::Ay => 0.1 * (2.0 * t).cos(),
            Channel::Az => -9.81 + 0.05 * (5.0 * t).sin(),
            Channel::Airspeed => 0.5 + 0.1 * t,
            Channel::Altitude => 152.4 + 0.3 * t,
            Channel::ClimbRate => 0.3,
            _ => 0.0,
        }
    };
    let groups: [(&str, f64, &[Channel]); 5] = [
        ("/controls", 50.0, &Channel::CONTROLS),
        ("/rates", 100.0, &[Channel::P, Channel::Q, Channel::R]),
        ("/attitude", 50.0, &[Channel::Phi, Channel::Theta, Channel::Psi]),
        ("/accelerations", 100.0, &[Channel::Ax, Channel::Ay, Channel::Az]),
        ("/air_data", 10.0, &[Channel::Airspeed, Channel::Altitude, Channel::ClimbRate]),
    ];
    let streams = groups
        .iter()
        .map(|(topic, rate, fields)| {
            let n = (3.0 * rate).round() as u64;
            let t_ns: Vec<u64> = (0..=n).map(|k| T0_NS + (k as f64 * 1e9 / rate).round() as u64).collect();
            let values =
                t_ns.iter().map(|t| fields.iter().map(|c| value(*c, (t - T0_NS) as f64 * 1e-9)).collect()).collect();
            TopicStream { topic: topic.to_string(), fields: fields.to_vec(), t_ns, values }
        })
        .collect();
    let metadata =
        [("type", "UH-1H"), ("gross_weight_lb", "6158"), ("cg_station_in", "139.74"), ("tail_number", "PY-FIXTURE")]
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
    let markers = vec![uh1h_fit::record::ManeuverMarker {
        name: "py-lat-step".into(),
        condition: uh1h_fit::record::maneuver::Condition::Hover,
        axis: Axis::Lateral,
        start_s: 5001.0,
        end_s: 5003.0,
        airspeed_kt: None,
    }];
    (streams, metadata, markers)
}

fn assert_same_record(a: &FlightRecord, b: &FlightRecord, channels: &[Channel], tol: f64) {
    assert_eq!(a.t_s.len(), b.t_s.len());
    for (x, y) in a.t_s.iter().zip(&b.t_s) {
        assert!((x - y).abs() < 1e-9, "time {x} vs {y}");
    }
    for ch in channels {
        let (va, vb) = (a.channel(*ch).unwrap(), b.channel(*ch).unwrap());
        for (i, (x, y)) in va.iter().zip(vb).enumerate() {
            assert!((x - y).abs() <= tol || (x.is_nan() && y.is_nan()), "{ch} sample {i}: {x} vs {y}");
        }
    }
}

#[test]
fn an_mcap_from_the_official_python_writer_reads_like_ours() {
    let py = read_file(&fixture("python-convention.mcap"), &IngestOptions::default()).unwrap();
    let (streams, metadata, markers) = python_flight_streams();
    let ours = read_bytes(
        to_mcap(&streams, &metadata, &markers).unwrap(),
        Format::Mcap,
        "ours.mcap",
        &IngestOptions::default(),
    )
    .unwrap();
    assert_same_record(&py, &ours, &Channel::ALL[..16], 1e-12);
    assert_eq!(py.metadata, ours.metadata);
    assert_eq!(py.metadata.gross_weight_lb, Some(6158.0));
    assert_eq!(py.markers, ours.markers);
    // psi crosses +-pi in the file and is unwrapped on reading.
    let psi = py.channel(Channel::Psi).unwrap();
    assert!(psi.windows(2).all(|w| (w[1] - w[0]).abs() < 0.01), "heading not unwrapped");
    assert!(*psi.last().unwrap() > std::f64::consts::PI);
}

#[test]
fn a_ros2_bag_reads_through_the_channel_map() {
    let map = ChannelMap::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("flightdata/ros2-imu.map.toml")).unwrap();
    let opts = IngestOptions { channel_map: map, ..IngestOptions::default() };
    let ros = read_file(&fixture("python-ros2.mcap"), &opts).unwrap();
    let conv = read_file(&fixture("python-convention.mcap"), &IngestOptions::default()).unwrap();
    // The IMU runs at 100 Hz, the convention's attitude at 50 Hz: compare the rates,
    // accelerations and controls sample for sample, the attitudes where both have data.
    let chans = [
        Channel::P,
        Channel::Q,
        Channel::R,
        Channel::Ax,
        Channel::Ay,
        Channel::Az,
        Channel::CollectiveIn,
        Channel::PedalIn,
    ];
    assert_same_record(&ros, &conv, &chans, 1e-9);
    for ch in [Channel::Phi, Channel::Theta, Channel::Psi] {
        let (a, b) = (ros.channel(ch).unwrap(), conv.channel(ch).unwrap());
        let worst = a
            .iter()
            .zip(b)
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(worst < 2e-5, "{ch}: {worst}");
    }
    assert!(ros.provenance.channels[&Channel::Q].source.contains("/imu/data field angular_velocity.y"));
}

fn mcap_of(streams: &[TopicStream]) -> Vec<u8> {
    to_mcap(streams, &[], &[]).unwrap()
}

fn read_err(bytes: Vec<u8>, format: Format) -> String {
    match read_bytes(bytes, format, "bad-record", &IngestOptions::default()) {
        Ok(_) => panic!("expected an error"),
        Err(e) => {
            let s = e.to_string();
            assert!(s.contains("bad-record"), "the error names the file: {s}");
            s
        }
    }
}

#[test]
fn truncated_and_corrupt_mcap_are_errors_that_say_so() {
    let (streams, metadata, markers) = python_flight_streams();
    let good = to_mcap(&streams, &metadata, &markers).unwrap();
    let cut = good[..good.len() / 2].to_vec();
    let e = read_err(cut.clone(), Format::Mcap);
    assert!(e.contains("truncated") || e.contains("cut off"), "{e}");
    // --salvage reads what is there.
    let salvage = IngestOptions { salvage_truncated: true, ..IngestOptions::default() };
    match read_bytes(cut, Format::Mcap, "cut.mcap", &salvage) {
        Ok(r) => assert!(r.provenance.warnings.iter().any(|w| w.contains("cut")), "{:?}", r.provenance.warnings),
        // Half a file may hold no complete chunk: then there is nothing to salvage.
        Err(e) => assert!(e.to_string().contains("missing") || e.to_string().contains("no data run"), "{e}"),
    }
    // A flipped byte inside the compressed data.
    let mut bad = good.clone();
    let mid = bad.len() / 3;
    bad[mid] ^= 0x5A;
    let e = read_err(bad, Format::Mcap);
    assert!(e.contains("MCAP") || e.contains("corrupt") || e.contains("bad message"), "{e}");
    assert!(read_err(b"definitely not an mcap file".to_vec(), Format::Mcap).contains("not an MCAP file"));
    assert!(read_err(Vec::new(), Format::Mcap).contains("is empty"));
}

#[test]
fn missing_required_channels_are_named() {
    let (streams, _, _) = python_flight_streams();
    let without_rates: Vec<TopicStream> = streams.into_iter().filter(|s| s.topic != "/rates").collect();
    let e = read_err(mcap_of(&without_rates), Format::Mcap);
    assert!(e.contains("p_rad_s is missing") && e.contains("/rates"), "{e}");
}

#[test]
fn a_csv_with_quoted_column_names_reads_as_one_without() {
    // (pyarrow and R quote every name in the header)
    let head = "time_s,collective_in,long_cyclic_in,lat_cyclic_in,pedal_in,p_rad_s,q_rad_s,r_rad_s";
    let body: String =
        (0..300).map(|i| format!("{},4,0,0,0,0,{},0\n", i as f64 * 0.01, (i as f64 * 0.1).sin())).collect();
    let plain = format!("{head}\n{body}");
    let quoted: Vec<String> = head.split(',').map(|c| format!("\"{c}\"")).collect();
    let quoted = format!("{}\n{body}", quoted.join(","));
    let a = read_bytes(plain.into_bytes(), Format::Csv, "plain.csv", &IngestOptions::default()).unwrap();
    let b = read_bytes(quoted.into_bytes(), Format::Csv, "quoted.csv", &IngestOptions::default()).unwrap();
    assert_eq!(a.t_s, b.t_s);
    assert_eq!(a.channels, b.channels);
}

#[test]
fn time_going_backwards_or_repeating_is_an_error() {
    let (mut streams, _, _) = python_flight_streams();
    let rates = streams.iter_mut().find(|s| s.topic == "/rates").unwrap();
    rates.t_ns.swap(10, 11);
    let e = read_err(mcap_of(&streams), Format::Mcap);
    assert!(e.contains("time goes backwards in /rates"), "{e}");
    let (mut streams, _, _) = python_flight_streams();
    let rates = streams.iter_mut().find(|s| s.topic == "/rates").unwrap();
    rates.t_ns[11] = rates.t_ns[10];
    let e = read_err(mcap_of(&streams), Format::Mcap);
    assert!(e.contains("repeated time stamp") && e.contains("5000.100000"), "{e}");
    let csv = "time_s,collective_in,long_cyclic_in,lat_cyclic_in,pedal_in,p_rad_s,q_rad_s,r_rad_s\n0.0,4,0,0,0,0,0,0\n0.02,4,0,0,0,0,0,0\n0.01,4,0,0,0,0,0,0\n";
    assert!(read_err(csv.as_bytes().to_vec(), Format::Csv).contains("time goes backwards"));
    // A merged multi-rate table may give rows of different channels one stamp
    // (another program's microsecond clock): read; the same channel twice at one
    // stamp is still an error, named by its column.
    let header = "time_s,collective_in,long_cyclic_in,lat_cyclic_in,pedal_in,p_rad_s,q_rad_s,r_rad_s\n";
    let mut rows = String::from(header);
    for k in 0..200 {
        let t = k as f64 * 0.02;
        rows.push_str(&format!("{t:.6},4,0,0,0,,,\n{t:.6},,,,,0.01,0,0\n"));
    }
    let r = read_bytes(rows.clone().into_bytes(), Format::Csv, "merged.csv", &IngestOptions::default()).unwrap();
    assert!(r.channel(Channel::P).is_some() && r.channel(Channel::CollectiveIn).is_some());
    let twice = format!("{header}0.0,4,0,0,0,0,0,0\n0.0,4,0,0,0,0,0,0\n0.02,4,0,0,0,0,0,0\n");
    let e = read_err(twice.into_bytes(), Format::Csv);
    assert!(e.contains("repeated time stamp") && e.contains("column `"), "{e}");
}

#[test]
fn nan_non_numeric_and_absurd_values_are_errors_naming_channel_and_time() {
    // A Python-style NaN in a JSON message.
    let (streams, _, _) = python_flight_streams();
    let mut bytes = mcap_of(&streams);
    // Uncompressed is simplest to tamper with: write a small uncompressed file by hand.
    let mut w = mcap::WriteOptions::new().compression(None).create(std::io::Cursor::new(Vec::new())).unwrap();
    let sid = w.add_schema("rates", "jsonschema", b"{}").unwrap();
    let cid = w.add_channel(sid, "/rates", "json", &Default::default()).unwrap();
    let header = |t: u64, seq: u32| mcap::records::MessageHeader {
        channel_id: cid,
        sequence: seq,
        log_time: t,
        publish_time: t,
    };
    w.write_to_known_channel(&header(1_000_000_000, 0), br#"{"p_rad_s": 0.1, "q_rad_s": 0.0, "r_rad_s": 0.0}"#)
        .unwrap();
    w.write_to_known_channel(&header(1_010_000_000, 1), br#"{"p_rad_s": NaN, "q_rad_s": 0.0, "r_rad_s": 0.0}"#)
        .unwrap();
    w.finish().unwrap();
    bytes.clear();
    bytes.extend(w.into_inner().into_inner());
    let e = read_err(bytes, Format::Mcap);
    assert!(e.contains("p_rad_s") && e.contains("non-finite") && e.contains("1.010"), "{e}");

    let head = "time_s,collective_in,long_cyclic_in,lat_cyclic_in,pedal_in,p_rad_s,q_rad_s,r_rad_s\n";
    let e = read_err(format!("{head}0.0,4,0,0,0,0,0,0\n0.01,4,0,0,0,NaN,0,0\n").into_bytes(), Format::Csv);
    assert!(e.contains("p_rad_s") && e.contains("non-finite") && e.contains("0.010"), "{e}");
    let e = read_err(format!("{head}0.0,4,0,0,0,0,0,0\n0.01,4,0,0,0,abc,0,0\n").into_bytes(), Format::Csv);
    assert!(e.contains("p_rad_s") && e.contains("`abc`") && e.contains("0.01"), "{e}");
    // Rates in deg/s where rad/s is expected.
    let rows: String =
        (0..300).map(|k| format!("{},4,0,0,0,{},0,0\n", k as f64 * 0.01, if k == 150 { 30.0 } else { 0.1 })).collect();
    let e = read_err(format!("{head}{rows}").into_bytes(), Format::Csv);
    assert!(e.contains("p_rad_s") && e.contains("physically absurd") && e.contains("1.500"), "{e}");
    let e = read_err(format!("{head}{rows}").replace("p_rad_s,", "roll_rate,").into_bytes(), Format::Csv);
    assert!(e.contains("p_rad_s is missing") && e.contains("column `p_rad_s`"), "{e}");
}

#[test]
fn unknown_extension_and_bad_maps_are_refused() {
    let e = read_file(Path::new("flight.parquet"), &IngestOptions::default()).unwrap_err();
    assert!(matches!(e, IngestError::UnknownExtension { .. }), "{e}");
    let e = ChannelMap::from_toml_str(
        "[[channel]]\nname = \"p_rad_s\"\ncolumn = \"x\"\nunit = \"rad/s\"\ngain = 2",
        "my.map.toml",
    )
    .unwrap_err();
    assert!(e.to_string().contains("my.map.toml") && e.to_string().contains("gain"), "{e}");
}

#[test]
fn corrupted_records_never_panic() {
    // Deterministic mutations of a valid MCAP and CSV: flips, cuts, splices.
    let (streams, metadata, markers) = python_flight_streams();
    let mcap = to_mcap(&streams, &metadata, &markers).unwrap();
    let csv = to_csv(&streams, &metadata, &markers).unwrap().into_bytes();
    let mut rng = uh1h_fit::rng::Rng::new(42);
    for (bytes, format) in [(mcap, Format::Mcap), (csv, Format::Csv)] {
        for _ in 0..150 {
            let mut b = bytes.clone();
            match rng.next_u64() % 4 {
                0 => {
                    let i = (rng.next_u64() as usize) % b.len();
                    b[i] ^= 1 << (rng.next_u64() % 8);
                }
                1 => b.truncate((rng.next_u64() as usize) % b.len()),
                2 => {
                    let i = (rng.next_u64() as usize) % b.len();
                    let j = (rng.next_u64() as usize) % b.len();
                    let (lo, hi) = (i.min(j), i.max(j));
                    b.drain(lo..hi.min(lo + 64));
                }
                _ => {
                    let i = (rng.next_u64() as usize) % b.len();
                    for k in 0..8 {
                        if i + k < b.len() {
                            b[i + k] = 0xFF;
                        }
                    }
                }
            }
            let _ = read_bytes(b, format, "mutant", &IngestOptions::default());
        }
    }
}

#[test]
fn detection_finds_every_planned_maneuver() {
    let plan = Plan::default_plan().unwrap();
    let s = synth(&plan, 3, false, false);
    let r = ingest_mcap(&s);
    let found = detect(&r);
    assert_eq!(found.len(), plan.maneuver.len(), "{:#?}", found.iter().map(|m| &m.name).collect::<Vec<_>>());
    for (m, f) in found.iter().zip(&s.flown) {
        let p = &f.maneuver;
        assert_eq!(m.axis, p.axis, "{}", p.name);
        let shape = match p.kind {
            Kind::Step => Shape::Step,
            Kind::Doublet => Shape::Doublet,
            Kind::Multistep3211 => Shape::Multistep3211,
            Kind::Sweep => Shape::Sweep,
        };
        assert_eq!(m.shape, shape, "{}", p.name);
        assert_eq!(m.condition, p.condition, "{}", p.name);
        assert!((m.start_s - f.input_start_s).abs() < 0.08, "{}: start {} vs {}", p.name, m.start_s, f.input_start_s);
        assert!(
            (m.amplitude_in / p.amplitude_in - 1.0).abs() < 0.12,
            "{}: amplitude {} vs {}",
            p.name,
            m.amplitude_in,
            p.amplitude_in
        );
        if p.kind == Kind::Step {
            assert!((m.hold_s - p.hold_s).abs() < 0.2, "{}: hold {} vs {}", p.name, m.hold_s, p.hold_s);
        }
        assert!(!m.marked);
    }
}

/// Detection through the pilot's hand: the plan flown in moderate turbulence,
/// and heavy (7400 lb, c.g. 136.5 in) in light and moderate, where the simulated
/// pilot's feedback holding the hover moves the pedal and the collective before
/// the designed input comes, lets the trim drift past the thresholds, and rides
/// on the input itself.  Measured on 32 records of the default plan so flown at
/// 6158 lb (calm, light and moderate; baseline and sample-truth coefficients), 2
/// of 512 maneuvers had their axis or shape misread (hover pedal doublets read
/// as steps), against 91 by the detector before it told a designed input from
/// the hand's; at 7400 lb (8 records, light and moderate) none of 128, against
/// 18; in severe turbulence 6 of 64, against 38; every test point was found.
/// Here: every maneuver of five records, at most one misread.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn detection_reads_the_designed_inputs_through_the_pilots_hand() {
    let p = Plan::default_plan().unwrap();
    // (the plan's [aircraft] is the weight sheet; the flight takes the set's loading)
    let heavy = uh1h_fit::coeffs::loading::with_loading(&baseline(), Some(7400.0), Some(136.5)).unwrap();
    let mut misread = Vec::new();
    for (set, seed, level) in [
        (baseline(), 1, Level::Moderate),
        (baseline(), 2, Level::Moderate),
        (baseline(), 3, Level::Moderate),
        (heavy.clone(), 1, Level::Light),
        (heavy.clone(), 2, Level::Moderate),
    ] {
        let s = generate(&set, &p, &SynthOptions { turbulence: Some(level), ..SynthOptions::new(seed) }).unwrap();
        let found = detect(&ingest_mcap(&s));
        assert_eq!(
            found.len(),
            p.maneuver.len(),
            "seed {seed}: {:#?}",
            found.iter().map(|m| &m.name).collect::<Vec<_>>()
        );
        for (m, f) in found.iter().zip(&s.flown) {
            let want = match f.maneuver.kind {
                Kind::Step => Shape::Step,
                Kind::Doublet => Shape::Doublet,
                Kind::Multistep3211 => Shape::Multistep3211,
                Kind::Sweep => Shape::Sweep,
            };
            // (the onset is traced back through the hand's own motion just before
            // the input: up to a few tenths of a second early in turbulence)
            assert!(
                (m.start_s - f.input_start_s).abs() < 0.5 || (m.axis, m.shape) != (f.maneuver.axis, want),
                "seed {seed}, {}: start {} vs {}",
                m.name,
                m.start_s,
                f.input_start_s
            );
            if (m.axis, m.shape) != (f.maneuver.axis, want) {
                misread.push(format!("seed {seed}: {} read as {}", f.maneuver.name, m.name));
            }
            // (a 60 kt point's trim may average 54 or 66 kt in moderate turbulence)
            assert_eq!(m.condition, f.maneuver.condition, "seed {seed}: {} read as {}", f.maneuver.name, m.name);
        }
    }
    assert!(misread.len() <= 1, "{misread:#?}");
}

/// The sweep plan (`flightdata/sweep-plan.toml`): every sweep is found, with
/// its axis, condition, amplitude and length, from the record alone and from
/// its markers; a time-domain fit selects none of them.
#[test]
fn sweeps_are_found_with_and_without_markers() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/flightdata/sweep-plan.toml")).unwrap();
    let plan = Plan::from_toml_str(&text, "sweep-plan.toml").unwrap();
    for markers in [false, true] {
        let s = synth(&plan, 7, false, markers);
        let found = detect(&ingest_mcap(&s));
        assert_eq!(found.len(), plan.maneuver.len(), "{:#?}", found.iter().map(|m| &m.name).collect::<Vec<_>>());
        for (m, f) in found.iter().zip(&s.flown) {
            let p = &f.maneuver;
            assert_eq!((m.axis, m.shape, m.marked), (p.axis, Shape::Sweep, markers), "{}", p.name);
            assert_eq!(m.condition, p.condition, "{}", p.name);
            // A sweep fades in over a quarter of its first cycle (2.5 s): the control
            // leaves its trim's scatter some 0.7 s after the input starts.
            assert!(
                (0.0..1.0).contains(&(m.start_s - f.input_start_s)),
                "{}: start {} vs {}",
                p.name,
                m.start_s,
                f.input_start_s
            );
            // (the pilot's slow corrections on the swept axis ride on its cycles)
            assert!((m.amplitude_in.abs() / p.amplitude_in - 1.0).abs() < 0.2, "{}: {}", p.name, m.amplitude_in);
            // (the window may run a few seconds into the pilot's recovery, whose
            // first swing can pass for one more half-cycle)
            assert!(
                (-2.5..4.5).contains(&(m.hold_s - p.duration_s)),
                "{}: length {} vs {}",
                p.name,
                m.hold_s,
                p.duration_s
            );
        }
        let spec = uh1h_fit::fit::spec::FitSpec::default_spec().unwrap();
        assert!(uh1h_fit::fit::select(&found, &spec).is_empty());
    }
}

#[test]
fn markers_override_detection() {
    let s = synth(&small_plan(), 4, false, true);
    let found = detect(&ingest_mcap(&s));
    assert_eq!(found.len(), 2);
    for (m, f) in found.iter().zip(&s.flown) {
        assert!(m.marked);
        assert_eq!(m.name, f.maneuver.name);
        // A marker at the onset is the onset.
        assert_eq!(m.start_s, f.input_start_s);
    }
}

/// A marker that leads the input by any time within the test point gives the
/// maneuver the marker at the onset gives: leads from one sample to 3 s (the
/// onset within 0.05 s, the marker's own time when it is less than 0.1 s early), on a
/// hover step and a 60 kt 3-2-1-1 (where a trim taken from the input's first
/// movement would read the input's reversal as its onset, or its sign flipped).
#[test]
fn a_marker_leading_the_input_by_any_time_finds_the_same_maneuver() {
    let s = synth(&small_plan(), 4, false, true);
    let r = ingest_mcap(&s);
    let at_onset = detect(&r);
    assert_eq!(at_onset.len(), 2);
    for lead_s in [0.01, 0.05, 0.12, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.8, 1.0, 2.0, 3.0] {
        let mut early = r.clone();
        for mk in early.markers.iter_mut() {
            mk.start_s -= lead_s;
        }
        let found = detect(&early);
        assert_eq!(found.len(), 2, "lead {lead_s} s");
        for (m, on) in found.iter().zip(&at_onset) {
            let what = format!("{} with the marker {lead_s} s early", on.name);
            if lead_s < 0.1 {
                // A marker that close before the onset is the onset.
                assert!(
                    (m.start_s - (on.start_s - lead_s)).abs() < 1e-6,
                    "{what}: onset {} vs {}",
                    m.start_s,
                    on.start_s
                );
            } else {
                // Found by the detector, which places the onset where the control
                // leaves the trim's noise: a few samples into a smooth input.
                assert!((m.start_s - on.start_s).abs() < 0.05, "{what}: onset {} vs {}", m.start_s, on.start_s);
            }
            assert_eq!((m.axis, m.shape, m.condition), (on.axis, on.shape, on.condition), "{what}");
            assert!(
                (m.amplitude_in - on.amplitude_in).abs() < 0.02,
                "{what}: amplitude {} vs {}",
                m.amplitude_in,
                on.amplitude_in
            );
            assert!((m.hold_s - on.hold_s).abs() < 0.05, "{what}: hold {} vs {}", m.hold_s, on.hold_s);
        }
    }
}

/// A marker that marks the test point (from the run's first sample, the input
/// 3 s later, in a record of the official Python writer) gives the maneuver a
/// marker at the input's onset gives; a marked window with no input is a warning
/// naming the marker, and no maneuver.
#[test]
fn markers_may_mark_the_test_point_and_the_input_is_found_in_it() {
    use uh1h_fit::record::maneuver::detect_all;
    let r = read_file(&fixture("python-testpoint.mcap"), &IngestOptions::default()).unwrap();
    assert_eq!(r.runs.len(), 2);
    let d = detect_all(&r);
    assert_eq!(d.maneuvers.len(), 1, "{:?}", d.maneuvers);
    assert_eq!(d.warnings.len(), 1, "{:?}", d.warnings);
    assert!(d.warnings[0].contains("`tp2-quiet`") && d.warnings[0].contains("holds no input"), "{}", d.warnings[0]);
    let tp = &d.maneuvers[0];
    // The same record with the marker at the onset instead.
    let mut at_onset = r.clone();
    at_onset.markers.truncate(1);
    at_onset.markers[0].start_s = 5003.0;
    let d_on = detect_all(&at_onset);
    let on = d_on.maneuvers.first().unwrap_or_else(|| panic!("{:?}", d_on.warnings));
    assert!((tp.start_s - 5003.0).abs() < 0.015, "onset {}", tp.start_s);
    assert!((tp.start_s - on.start_s).abs() < 1e-9, "{} vs {}", tp.start_s, on.start_s);
    assert_eq!((tp.axis, tp.shape, tp.condition), (on.axis, on.shape, on.condition));
    assert!((tp.amplitude_in - on.amplitude_in).abs() < 0.01 && (tp.amplitude_in - 1.0).abs() < 0.01, "{tp:?}");
    assert!((tp.hold_s - on.hold_s).abs() < 0.02);
    assert!(tp.airspeed_ft_s.is_finite() && on.airspeed_ft_s.is_finite());
    // The trim segment runs from the marked start to the onset.
    assert_eq!((tp.trim_start_s, tp.trim_end_s), (5000.0, tp.start_s));
    // And the fit can take it (the trim airspeed is known, the window holds the input).
    let spec = uh1h_fit::fit::FitSpec::default_spec().unwrap();
    let windows = uh1h_fit::fit::windows(&r, &d.maneuvers, &spec);
    assert_eq!(windows.len(), 1);
    let problem = uh1h_fit::fit::OutputErrorProblem::new(
        &r,
        &d.maneuvers,
        uh1h_fit::tm73254::Tm73254::for_record(&r),
        uh1h_fit::coeffs::Coefficients::baseline().unwrap(),
        &spec,
    )
    .unwrap();
    assert_eq!(problem.maneuvers[0].pre_samples, 100);
}

/// A bag entirely in ROS 2 messages (no JSON topic), stamped from the epoch, of
/// the official Python writer: Imu at its header stamps, JointState positions in
/// metres selected by joint name in a changing order, a Joy axis, a
/// Float64MultiArray, a custom attitude message in degrees, std_msgs/String
/// markers.  Read through a map, every channel is the flight's closed form.
#[test]
fn a_bag_of_ros2_messages_of_any_type_reads_through_a_map() {
    let map_path = fixture("python-ros2-any.map.toml");
    let opts = IngestOptions { channel_map: ChannelMap::load(&map_path).unwrap(), ..IngestOptions::default() };
    let r = read_file(&fixture("python-ros2-any.mcap"), &opts).unwrap();
    // In seconds of the first stamp's UTC day (midnight here), at exact rates (from the epoch in f64 seconds
    // a 100 Hz channel would read as 100.0000954 Hz).
    assert_eq!(r.start_utc().as_deref(), Some("2026-12-12T00:00:00.000Z"));
    assert_eq!(r.clock_origin_ns, 1_797_033_600_000_000_000);
    assert_eq!((r.t_s[0], r.t_s.len()), (0.0, 301));
    for (ch, hz) in
        [(Channel::P, 100.0), (Channel::CollectiveIn, 50.0), (Channel::Phi, 50.0), (Channel::Airspeed, 10.0)]
    {
        let rate = r.provenance.channels[&ch].rate_hz;
        assert!((rate / hz - 1.0).abs() < 1e-9, "{ch}: {rate} Hz");
    }
    // The flight of make_fixtures.py at the record's sample times (the IMU at its
    // header stamps, not 3 ms later at its log time), in record units, to the
    // decimals the fixture writes (the pedal is a float32 joystick axis).
    let flight = python_flight_streams().0;
    let closed = |ch: Channel, t: f64| -> f64 {
        let s = flight.iter().find(|s| s.fields.contains(&ch)).unwrap();
        let k = s.fields.iter().position(|c| *c == ch).unwrap();
        let i = s.t_ns.iter().position(|&t_ns| ((t_ns as f64 - 5e12) * 1e-9 - t).abs() < 1e-6).unwrap();
        s.values[i][k]
    };
    // Every mapped channel, to half the last decimal the fixture writes (and a
    // float32's rounding for the joystick axis); the heading, written in degrees
    // wrapped at ±180, reads unwrapped.
    for (ch, decimals) in [
        (Channel::P, 6),
        (Channel::Q, 6),
        (Channel::R, 6),
        (Channel::Phi, 6),
        (Channel::Theta, 6),
        (Channel::Psi, 6),
        (Channel::Ax, 4),
        (Channel::Ay, 4),
        (Channel::Az, 4),
        (Channel::CollectiveIn, 4),
        (Channel::LongCyclicIn, 4),
        (Channel::LatCyclicIn, 4),
        (Channel::PedalIn, 4),
        (Channel::Airspeed, 3),
        (Channel::Altitude, 2),
        (Channel::ClimbRate, 3),
    ] {
        let tol = 0.5 * 10f64.powi(-decimals) + if ch == Channel::PedalIn { 1e-7 } else { 0.0 };
        let v = r.channel(ch).unwrap_or_else(|| panic!("{ch} is not read"));
        let mut compared = 0;
        for (k, t) in r.t_s.iter().enumerate().step_by(10) {
            // (the lateral step is interpolated across its one sample)
            if ch == Channel::LatCyclicIn && (t - 1.0).abs() < 0.03 {
                continue;
            }
            let (got, want) = (v[k] * ch.record_per_model(), closed(ch, *t));
            let mut diff = got - want;
            if ch == Channel::Psi {
                // The closed form is written wrapped; the record is unwrapped.
                diff = (diff + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
            }
            assert!(diff.abs() <= tol + 1e-9 * want.abs(), "{ch} at {t}: {got} vs {want}");
            compared += 1;
        }
        assert!(compared >= 30, "{ch}: {compared} samples compared");
    }
    let psi = r.channel(Channel::Psi).unwrap();
    assert!(psi.windows(2).all(|w| (w[1] - w[0]).abs() < 0.01), "the heading reads unwrapped");
    // The marker, a JSON text in a std_msgs/String, on the record's clock.
    assert_eq!(r.markers.len(), 1);
    assert_eq!((r.markers[0].name.as_str(), r.markers[0].start_s, r.markers[0].end_s), ("py-lat-step", 1.0, 3.0));
    let m = detect(&r);
    assert_eq!((m.len(), m[0].axis, m[0].shape), (1, Axis::Lateral, Shape::Step));
}

/// A map's path that the message type does not have is refused before any
/// sample is read, naming the file, the topic, the field and the type; a joint
/// name a message does not hold names the time too.
#[test]
fn ros2_map_errors_name_the_file_topic_field_and_time() {
    let text = std::fs::read_to_string(fixture("python-ros2-any.map.toml")).unwrap();
    let read = |from: &str, to: &str| -> String {
        assert!(text.contains(from), "{from}");
        let map = ChannelMap::from_toml_str(&text.replacen(from, to, 1), "edited.map.toml").unwrap();
        let opts = IngestOptions { channel_map: map, ..IngestOptions::default() };
        read_file(&fixture("python-ros2-any.mcap"), &opts).unwrap_err().to_string()
    };
    let e = read("angular_velocity.x", "angular_velocity.w");
    for needle in ["python-ros2-any.mcap", "/imu/data", "angular_velocity.w", "geometry_msgs/Vector3"] {
        assert!(e.contains(needle), "{needle}: {e}");
    }
    let e = read("position[name == 'lateral']", "position[name == 'rudder']");
    for needle in ["python-ros2-any.mcap", "/controls/joints", "`rudder` is not among", "t = 0.000 s"] {
        assert!(e.contains(needle), "{needle}: {e}");
    }
    let e = read("data[2]", "data[7]");
    assert!(e.contains("/air") && e.contains("3 elements") && e.contains("t = 0.000 s"), "{e}");
    let e = read("angles.heading_deg", "angles");
    assert!(e.contains("/attitude") && e.contains("uh1h_msgs/Euler") && e.contains("not a number"), "{e}");
    // A path into a string, and header stamps for a topic without them.
    let e = read("field = \"data[0]\"\nunit = \"m/s\"", "field = \"layout.dim[0].label\"\nunit = \"m/s\"");
    assert!(e.contains("a string"), "{e}");
    let headed = text.replace("topic = \"/air\"", "topic = \"/air\"\ntime = \"header\"");
    let map = ChannelMap::from_toml_str(&headed, "edited.map.toml").unwrap();
    let opts = IngestOptions { channel_map: map, ..IngestOptions::default() };
    let e = read_file(&fixture("python-ros2-any.mcap"), &opts).unwrap_err().to_string();
    for needle in ["python-ros2-any.mcap", "/air", "std_msgs/msg/Float64MultiArray", "no header.stamp"] {
        assert!(e.contains(needle), "{needle}: {e}");
    }
    // Bad path syntax is an error of the map itself.
    let e = ChannelMap::from_toml_str(&text.replacen("axes[2]", "axes[two]", 1), "edited.map.toml").unwrap_err();
    assert!(e.to_string().contains("edited.map.toml") && e.to_string().contains("axes[two]"), "{e}");
}

/// The python flight as a CSV stamped in integer nanoseconds since the epoch,
/// starting `start_ns` after 1970, without its first `skip` rows.
fn epoch_csv(start_ns: i64, skip: usize) -> FlightRecord {
    let (streams, metadata, markers) = python_flight_streams();
    let csv = to_csv(&streams, &metadata, &markers).unwrap();
    let mut out = String::new();
    let mut header_done = false;
    let mut rows = 0;
    for line in csv.lines() {
        if line.starts_with('#') {
            if let Some(m) = line.strip_prefix("# maneuver = ") {
                let f: Vec<&str> = m.split(", ").collect();
                let shift = |s: &str| format!("{:.3}", s.parse::<f64>().unwrap() - 5000.0 + start_ns as f64 * 1e-9);
                out.push_str(&format!("# maneuver = {}, {}, {}, {}, {}\n", f[0], f[1], f[2], shift(f[3]), shift(f[4])));
            } else {
                out.push_str(line);
                out.push('\n');
            }
            continue;
        }
        if !header_done {
            out.push_str(&line.replacen("time_s", "t_ns", 1));
            out.push('\n');
            header_done = true;
            continue;
        }
        rows += 1;
        if rows <= skip {
            continue;
        }
        let (t, rest) = line.split_once(',').unwrap();
        let ns = ((t.parse::<f64>().unwrap() - 5000.0) * 1e9).round() as i64 + start_ns;
        out.push_str(&format!("{ns},{rest}\n"));
    }
    let map = ChannelMap::from_toml_str("[time]\ncolumn = \"t_ns\"\nunit = \"ns\"\n", "ns.map.toml").unwrap();
    read_bytes(out.into_bytes(), Format::Csv, "epoch.csv", &IngestOptions { channel_map: map, ..Default::default() })
        .unwrap()
}

/// A CSV stamped in integer nanoseconds since the epoch is read to the
/// nanosecond, in seconds of the UTC day of its first stamp, as an MCAP is: the
/// time of day, the same in a cut of the record as in the whole.
#[test]
fn an_epoch_stamped_csv_is_read_in_seconds_of_its_utc_day() {
    let midnight_ns: i64 = 1_797_033_600_000_000_000;
    let r = epoch_csv(midnight_ns, 0);
    assert_eq!(r.start_utc().as_deref(), Some("2026-12-12T00:00:00.000Z"));
    assert_eq!((r.t_s[0], r.clock_origin_ns), (0.0, midnight_ns));
    let rate = r.provenance.channels[&Channel::P].rate_hz;
    assert!((rate / 100.0 - 1.0).abs() < 1e-9, "{rate} Hz");
    assert!((r.markers[0].start_s - 1.0).abs() < 1e-3, "{:?}", r.markers);
    // At 13:45:10.25 UTC, whole and cut half a second in.
    let day_s = 13.0 * 3600.0 + 45.0 * 60.0 + 10.25;
    let start_ns = midnight_ns + (day_s * 1e9) as i64;
    let whole = epoch_csv(start_ns, 0);
    let cut = epoch_csv(start_ns, 50);
    assert_eq!(whole.start_utc().as_deref(), Some("2026-12-12T13:45:10.250Z"));
    assert_eq!(cut.start_utc().as_deref(), Some("2026-12-12T13:45:10.750Z"));
    assert_eq!((whole.t_s[0], whole.clock_origin_ns), (day_s, midnight_ns));
    assert_eq!(cut.clock_origin_ns, midnight_ns);
    assert_eq!(&whole.t_s[50..], &cut.t_s[..], "the same samples at the same times");
    assert!((whole.markers[0].start_s - (day_s + 1.0)).abs() < 1e-3, "{:?}", whole.markers);
    let rate = whole.provenance.channels[&Channel::P].rate_hz;
    assert!((rate / 100.0 - 1.0).abs() < 1e-9, "{rate} Hz");
}

#[test]
fn the_same_seed_gives_the_same_bytes() {
    let plan = small_plan();
    let a = synth(&plan, 77, false, false);
    let b = synth(&plan, 77, false, false);
    let c = synth(&plan, 78, false, false);
    let bytes = |s: &Synthesis| to_mcap(&s.streams, &s.metadata, &s.markers).unwrap();
    // (compared by hash: a failing assert should not print megabytes)
    let hash = |b: Vec<u8>| uh1h_fit::io::sha256_hex(&b);
    assert_eq!(hash(bytes(&a)), hash(bytes(&b)));
    assert_ne!(hash(bytes(&a)), hash(bytes(&c)));
    let csv = |s: &Synthesis| to_csv(&s.streams, &s.metadata, &s.markers).unwrap().into_bytes();
    assert_eq!(hash(csv(&a)), hash(csv(&b)));
}

#[test]
fn the_shipped_sample_record_holds_the_report_flight_test() {
    let r = read_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("flightdata/sample-flight.mcap"),
        &IngestOptions::default(),
    )
    .unwrap();
    let m = detect(&r);
    assert_eq!(m.len(), 16);
    assert_eq!(m.iter().filter(|m| m.condition.is_hover()).count(), 8);
    assert_eq!(m.iter().filter(|m| m.shape == Shape::Step).count(), 8);
    assert_eq!(r.metadata.gross_weight_lb, Some(6158.0));
    let bytes =
        std::fs::metadata(Path::new(env!("CARGO_MANIFEST_DIR")).join("flightdata/sample-flight.mcap")).unwrap().len();
    assert!(bytes < 5_000_000, "the sample record should stay a few MB: {bytes} bytes");
}

#[test]
fn the_time_base_rate_is_chosen() {
    let r = read_bytes(
        to_mcap(&python_flight_streams().0, &[], &[]).unwrap(),
        Format::Mcap,
        "f.mcap",
        &IngestOptions { rate_hz: 50.0, ..IngestOptions::default() },
    )
    .unwrap();
    assert!((r.dt_s - 0.02).abs() < 1e-15);
    assert_eq!(r.len(), 151);
}

/// Found by `fuzz/ingest_mcap`: a record whose string claims 0xFFFFFFFF bytes made
/// the `mcap` crate reserve 4 GiB before reading it.  The length prefixes are
/// checked against the record first: a clean error that names the field.
#[test]
fn a_corrupt_length_prefix_is_an_error_not_an_allocation() {
    let path = fixture("fuzz-mcap-string-length.mcap");
    let bytes = std::fs::read(&path).unwrap();
    for salvage in [false, true] {
        let opts = IngestOptions { salvage_truncated: salvage, ..Default::default() };
        let err = read_bytes(bytes.clone(), Format::Mcap, "fuzz.mcap", &opts).unwrap_err().to_string();
        assert!(err.contains("fuzz.mcap"), "{err}");
        assert!(err.contains("runs past the end of the record") && err.contains("of the metadata"), "{err}");
    }
}

/// A CSV column beyond the convention whose header is a channel name is a
/// channel of the record, as read (a model the user writes may take it); a
/// column of text is none, and is said to be ignored; a record of another
/// aircraft needs only the channels its model asks for, and is not held to
/// the UH-1H's plausible values.
#[test]
fn csv_columns_beyond_the_convention_are_channels_in_their_own_units() {
    let mut csv = String::from("time_s,elevator_rad,alpha_rad,airspeed_m_s,remark\n");
    for k in 0..300 {
        let t = k as f64 * 0.01;
        csv += &format!(
            "{t},{},{},130.0,{}\n",
            -0.02 + 0.001 * (t * 3.0).sin(),
            0.05 + 0.01 * t,
            if k == 7 { "gust" } else { "" }
        );
    }
    let alpha = Channel::of_name("alpha_rad").unwrap();
    let elevator = Channel::of_name("elevator_rad").unwrap();
    // The UH-1H's read refuses it: its controls are missing.
    let e = read_bytes(csv.clone().into_bytes(), Format::Csv, "other.csv", &IngestOptions::default()).unwrap_err();
    assert!(e.to_string().contains("other.csv") && e.to_string().contains("collective_in"), "{e}");
    let opts = IngestOptions { required: vec![elevator, alpha], uh1h_limits: false, ..IngestOptions::default() };
    let r = read_bytes(csv.into_bytes(), Format::Csv, "other.csv", &opts).unwrap();
    assert!((r.channel(alpha).unwrap()[100] - 0.06).abs() < 1e-9, "held as read, in rad");
    assert!((r.channel(elevator).unwrap()[0] + 0.02).abs() < 1e-9);
    assert!((r.channel(Channel::Airspeed).unwrap()[0] * 0.3048 - 130.0).abs() < 1e-9, "the convention's: in ft/s");
    assert!(
        r.provenance.warnings.iter().any(|w| w.contains("`remark`") && w.contains("ignored")),
        "{:?}",
        r.provenance.warnings
    );
    // Written back, the channels beyond the convention keep their columns.
    let back = r.to_csv(&[]);
    assert!(back.lines().find(|l| l.starts_with("time_s")).unwrap().contains("alpha_rad"));
}
