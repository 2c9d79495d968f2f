//! Schema v3 in session terms: a second of ticks (256 TickRecords, their received and sent
//! frames and their predictions) packed into one block message per topic, and unpacked back
//! into exactly the per-tick records schema v2 logged, byte for byte, so that replay,
//! reports and the bit-for-bit check read every version alike.
//!
//! Predictions are stored as counts of a grid finer than the sensor's resolution and
//! residuals not at all (both in prediction_record.rs): a v3 residual is `measured −
//! predicted` with the stored prediction, recomputed from the tick block when unpacked. Blocks are aligned to multiples of 256 ticks, so one block is one second of
//! session and one MCAP chunk (the writer flushes after each prediction block).

use gustrig_control::predictor::{PREDICTED_CHANNELS, Prediction};
use gustrig_control::record::{CHANNELS, N_CHANNELS};
use gustrig_control::{TICK_NS, TickRecord};
use gustrig_frames::RawFrame;
use gustrig_telemetry::signals::{self, ChannelSample, Signals};
use gustrig_telemetry::{Block, BlockError, Column, Topic, can_frames_json};

use crate::prediction_record::{v3_count, v3_prediction_json, v3_value};

/// Ticks per block: one second, the writer's chunk cadence.
pub const BLOCK_TICKS: u64 = 256;

/// One tick's frames as unpacked: the tick and each frame with its time.
pub type TickFrames = (u64, Vec<(u64, RawFrame)>);

/// One block message: topic, log time (the block's last tick), payload.
pub type BlockMessage = (Topic, u64, Vec<u8>);

/// Accumulates ticks and emits their blocks every 256 ticks (and at `finish`), and each
/// tick's `/controller/signals` message as it comes. Owned by the thread that sees each
/// tick's record, frames and prediction together (the predictor's).
#[derive(Debug, Default)]
pub struct Packer {
    recs: Vec<TickRecord>,
    rx: Vec<(u32, u64, RawFrame)>,
    tx: Vec<(u32, u64, RawFrame)>,
    preds: Vec<Option<Prediction>>,
    /// The last tick's time on the loop clock, when the runner has one (the real clock):
    /// the blocks are logged at it instead of the last tick's nominal time.
    stamp_ns: Option<u64>,
}

impl Packer {
    /// The loop clock's time of the tick pushed next (its SYNC time).
    pub fn stamp(&mut self, now_ns: u64) {
        self.stamp_ns = Some(now_ns);
    }

    pub fn new() -> Self {
        Self {
            recs: Vec::with_capacity(BLOCK_TICKS as usize),
            rx: Vec::with_capacity(4 * BLOCK_TICKS as usize),
            tx: Vec::with_capacity(2 * BLOCK_TICKS as usize),
            preds: Vec::with_capacity(BLOCK_TICKS as usize),
            stamp_ns: None,
        }
    }

    /// Adds one tick; pushes the block messages onto `out` when it ends a block.
    pub fn push<'a>(
        &mut self,
        rec: &TickRecord,
        rx: impl IntoIterator<Item = (u64, &'a RawFrame)>,
        tx: impl IntoIterator<Item = (u64, &'a RawFrame)>,
        pred: Option<&Prediction>,
        out: &mut Vec<BlockMessage>,
    ) {
        // A tick that does not follow the last one (never in a run) starts a new block.
        if self
            .recs
            .last()
            .is_some_and(|l| l.tick.checked_add(1) != Some(rec.tick))
        {
            self.finish(out);
        }
        let stamp = self.stamp_ns.unwrap_or(rec.time_ns);
        out.push((Topic::Signals, stamp, signals_message(rec, pred)));
        let i = self.recs.len() as u32;
        self.recs.push(*rec);
        self.rx.extend(rx.into_iter().map(|(t, f)| (i, t, *f)));
        self.tx.extend(tx.into_iter().map(|(t, f)| (i, t, *f)));
        self.preds.push(pred.copied());
        if (rec.tick + 1).is_multiple_of(BLOCK_TICKS) {
            self.finish(out);
        }
    }

    /// Emits the ticks held (a partial block at the end of a run).
    pub fn finish(&mut self, out: &mut Vec<BlockMessage>) {
        let (Some(first), Some(last)) = (self.recs.first(), self.recs.last()) else {
            return;
        };
        let (first_tick, t) = (first.tick, self.stamp_ns.unwrap_or(last.time_ns));
        let n = self.recs.len() as u32;
        out.push((
            Topic::CanRx,
            t,
            frames_block(first_tick, n, &self.rx).encode(),
        ));
        out.push((
            Topic::CanTx,
            t,
            frames_block(first_tick, n, &self.tx).encode(),
        ));
        out.push((Topic::Tick, t, tick_block(&self.recs).encode()));
        out.push((
            Topic::Prediction,
            t,
            prediction_block(first_tick, &self.preds).encode(),
        ));
        self.recs.clear();
        self.rx.clear();
        self.tx.clear();
        self.preds.clear();
    }
}

/// The metadata entry naming `/controller/signals`' channels (every runner and replay
/// writes it, so the topic's descriptor matches what [`Packer`] encodes).
pub fn signal_channels_entry() -> (String, String) {
    (
        gustrig_telemetry::schema::SIGNAL_CHANNELS_KEY.to_string(),
        CHANNELS.join(","),
    )
}

/// One tick's `gustrig.Signals`: every channel by name with its prediction and residual
/// (the gust channel's prediction is the angle the predictor was fed), absent values absent.
fn signals_message(rec: &TickRecord, pred: Option<&Prediction>) -> Vec<u8> {
    let mut channels = [ChannelSample::default(); N_CHANNELS];
    for (i, c) in channels.iter_mut().enumerate() {
        let sampled = rec.sample_age_ticks[i] != u32::MAX;
        c.measured = sampled.then_some(rec.values[i]);
        c.age_ticks = sampled.then_some(rec.sample_age_ticks[i]);
        c.predicted = pred.and_then(|p| {
            if i < PREDICTED_CHANNELS {
                Some(p.predicted[i])
            } else if CHANNELS[i] == "gust_angle_rad" {
                Some(p.gust_angle_rad)
            } else {
                None
            }
        });
        c.residual = match (c.measured, c.predicted) {
            (Some(m), Some(p)) => Some(m - p),
            _ => None,
        };
        c.saturated = rec.saturated_mask & (1 << i) != 0;
        c.fault = rec.fault_mask & (1 << i) != 0;
    }
    let word = |v: serde_json::Result<String>| v.unwrap_or_default().trim_matches('"').to_string();
    let (state, phase) = (
        word(serde_json::to_string(&rec.state)),
        word(serde_json::to_string(&rec.phase)),
    );
    let trip = rec.trip.map(|t| t.describe());
    let mut out = Vec::with_capacity(320);
    signals::encode(
        &Signals {
            tick: rec.tick,
            state: &state,
            phase: &phase,
            segment: rec.segment,
            recording: rec.recording,
            trip: trip.as_deref(),
            channels: &channels,
            airspeed_mps: rec.airspeed_mps,
            target_airspeed_mps: rec.target_airspeed_mps,
            drive_speed_rev_per_s: rec.drive_speed_rev_per_s,
            cylinder_angle_rad: rec.cylinder_angle_rad,
            gust_frequency_hz: rec.gust_frequency_hz,
            drive_state: rec.drive_state,
            cmd_enable: rec.cmd_enable,
            cmd_quick_stop: rec.cmd_quick_stop,
            cmd_speed_rev_per_s: rec.cmd_speed_rev_per_s,
            prediction_late: pred.map(|p| p.late),
        },
        &mut out,
    );
    out
}

fn tick_block(recs: &[TickRecord]) -> Block {
    let mut b = Block {
        first_tick: recs.first().map_or(0, |r| r.tick),
        count: recs.len() as u32,
        ..Block::default()
    };
    let ints = |name: &str, f: &dyn Fn(&TickRecord) -> i64| Column::ints(name, recs.iter().map(f));
    let f64s = |name: &str, f: &dyn Fn(&TickRecord) -> f64| {
        Column::f64s(name, &recs.iter().map(f).collect::<Vec<_>>())
    };
    // Enumerations by their JSON spelling, so the dictionary reads as the per-tick JSON does.
    let words = |b: &mut Block, f: &dyn Fn(&TickRecord) -> String| -> Vec<i64> {
        recs.iter().map(|r| b.intern(&f(r))).collect()
    };
    // Serialising these enums cannot fail.
    let state = words(&mut b, &|r| {
        serde_json::to_string(&r.state).unwrap_or_default()
    });
    let phase = words(&mut b, &|r| {
        serde_json::to_string(&r.phase).unwrap_or_default()
    });
    let trip = words(&mut b, &|r| {
        serde_json::to_string(&r.trip).unwrap_or_default()
    });
    let mut cols = vec![
        ints("tick", &|r| r.tick as i64),
        ints("time_ns", &|r| r.time_ns as i64),
        Column::ints("state", state),
        Column::ints("phase", phase),
        ints("segment", &|r| i64::from(r.segment)),
        ints("recording", &|r| i64::from(r.recording)),
        Column::ints("trip", trip),
    ];
    for c in 0..N_CHANNELS {
        cols.push(f64s(&format!("values.{c}"), &|r| r.values[c]));
    }
    for c in 0..N_CHANNELS {
        cols.push(ints(&format!("sample_age_ticks.{c}"), &|r| {
            i64::from(r.sample_age_ticks[c])
        }));
    }
    cols.extend([
        ints("saturated_mask", &|r| i64::from(r.saturated_mask)),
        ints("fault_mask", &|r| i64::from(r.fault_mask)),
        f64s("airspeed_mps", &|r| r.airspeed_mps),
        f64s("target_airspeed_mps", &|r| r.target_airspeed_mps),
        f64s("drive_speed_rev_per_s", &|r| r.drive_speed_rev_per_s),
        // The drive reports counts of 2π/65536.
        Column::f64s_scaled(
            "cylinder_angle_rad",
            &recs
                .iter()
                .map(|r| r.cylinder_angle_rad)
                .collect::<Vec<_>>(),
            gustrig_frames::messages::drive_status::signals::CYLINDER_ANGLE.factor,
        ),
        ints("drive_state", &|r| i64::from(r.drive_state)),
        f64s("gust_frequency_hz", &|r| r.gust_frequency_hz),
        ints("cmd_enable", &|r| i64::from(r.cmd_enable)),
        ints("cmd_quick_stop", &|r| i64::from(r.cmd_quick_stop)),
        f64s("cmd_speed_rev_per_s", &|r| r.cmd_speed_rev_per_s),
        ints("cmd_counter", &|r| i64::from(r.cmd_counter)),
        ints("frames_rx", &|r| i64::from(r.frames_rx)),
        ints("decode_errors", &|r| i64::from(r.decode_errors)),
        ints("overruns", &|r| i64::from(r.overruns)),
    ]);
    b.columns = cols;
    b
}

/// The coarsest unit dividing every frame time of a block: virtual-bus times are multiples
/// of 250 ns, real-clock ones of 1 µs (the runner's resolution), so they cost no digits.
const TIME_UNITS_NS: [u64; 4] = [1000, 250, 10, 1];

/// The last data seen of frame `id` (zeros before the first), which the transposed data
/// column is coded against; a block has a handful of ids, so a list beats a map.
fn previous_bytes(prev: &mut Vec<(u16, [u8; 8])>, id: u16) -> &mut [u8; 8] {
    let i = match prev.iter().position(|(i, _)| *i == id) {
        Some(i) => i,
        None => {
            prev.push((id, [0; 8]));
            prev.len() - 1
        }
    };
    &mut prev[i].1
}

/// Frames as columns: per tick their number, per frame its time (in the block's
/// `time_unit_ns`, from its tick's), id and length, and the data transposed by byte position, each byte as
/// the difference from the same byte of the previous frame with the same id (counters and
/// slowly moving values become runs that compress to nothing).
fn frames_block(first_tick: u64, n: u32, frames: &[(u32, u64, RawFrame)]) -> Block {
    let mut per_tick = vec![0i64; n as usize];
    for (i, _, _) in frames {
        per_tick[*i as usize] += 1;
    }
    let unit = TIME_UNITS_NS
        .into_iter()
        .find(|u| frames.iter().all(|(_, t, _)| t.is_multiple_of(*u)))
        .unwrap_or(1);
    let tick_time = |i: u32| (first_tick + u64::from(i)) * TICK_NS;
    let mut data = Vec::with_capacity(frames.len() * 8);
    let mut prev: Vec<(u16, [u8; 8])> = Vec::new();
    for pos in 0..8 {
        prev.clear();
        for (_, _, f) in frames {
            let bytes = f.data();
            let Some(&b) = bytes.get(pos) else { continue };
            let p = previous_bytes(&mut prev, f.id());
            data.push(b.wrapping_sub(p[pos]));
            p[pos] = b;
        }
    }
    Block {
        first_tick,
        count: n,
        dictionary: Vec::new(),
        columns: vec![
            Column::ints("frames", per_tick),
            Column::ints("time_unit_ns", [unit as i64]),
            // From the tick's time, in whole units (the tick's own time rounded down).
            Column::ints(
                "offset",
                frames.iter().map(|(i, t, _)| {
                    ((t / unit) as i64).wrapping_sub((tick_time(*i) / unit) as i64)
                }),
            ),
            Column::ints("id", frames.iter().map(|(_, _, f)| i64::from(f.id()))),
            Column::ints("dlc", frames.iter().map(|(_, _, f)| f.data().len() as i64)),
            Column::bytes("data", data),
        ],
    }
}

/// Predictions as grid counts (prediction_record.rs); a missing one repeats the last count,
/// which costs nothing.
fn prediction_block(first_tick: u64, preds: &[Option<Prediction>]) -> Block {
    let counts = |name: &str, c: usize, f: &dyn Fn(&Prediction) -> f64| {
        let mut last = 0;
        Column::ints(
            name,
            preds.iter().map(|p| {
                if let Some(p) = p {
                    last = v3_count(c, f(p));
                }
                last
            }),
        )
    };
    let mut cols = vec![
        Column::ints("present", preds.iter().map(|p| i64::from(p.is_some()))),
        Column::ints(
            "late",
            preds.iter().map(|p| i64::from(p.is_some_and(|p| p.late))),
        ),
    ];
    for c in 0..PREDICTED_CHANNELS {
        cols.push(counts(&format!("predicted.{c}"), c, &|p| p.predicted[c]));
    }
    cols.push(counts("gust_angle_rad", PREDICTED_CHANNELS, &|p| {
        p.gust_angle_rad
    }));
    Block {
        first_tick,
        count: preds.len() as u32,
        dictionary: Vec::new(),
        columns: cols,
    }
}

/// The tick records of a tick block.
pub fn unpack_ticks(b: &Block) -> Result<Vec<TickRecord>, BlockError> {
    let n = b.count as usize;
    let ints = |name: &str| b.column(name).and_then(|c| c.to_ints(n));
    let f64s = |name: &str| b.column(name).and_then(|c| c.to_f64s(n));
    let narrow = |name: &str, v: i64, max: i64| -> Result<i64, BlockError> {
        if (0..=max).contains(&v) {
            Ok(v)
        } else {
            Err(BlockError::Column {
                column: name.into(),
                what: format!("{v} outside 0..={max}"),
            })
        }
    };
    let word = |name: &str, i: i64| -> Result<&str, BlockError> {
        b.word(i).map_err(|_| BlockError::Column {
            column: name.into(),
            what: format!("dictionary index {i} beyond {} entries", b.dictionary.len()),
        })
    };
    let parse = |name: &str, s: &str| BlockError::Column {
        column: name.into(),
        what: format!("{s:?} is not a known value"),
    };
    let tick = ints("tick")?;
    let time_ns = ints("time_ns")?;
    let (state, phase, trip) = (ints("state")?, ints("phase")?, ints("trip")?);
    let (segment, recording) = (ints("segment")?, ints("recording")?);
    let mut values = Vec::with_capacity(N_CHANNELS);
    let mut ages = Vec::with_capacity(N_CHANNELS);
    for c in 0..N_CHANNELS {
        values.push(f64s(&format!("values.{c}"))?);
        ages.push(ints(&format!("sample_age_ticks.{c}"))?);
    }
    let cols_i: Vec<Vec<i64>> = [
        "saturated_mask",
        "fault_mask",
        "drive_state",
        "cmd_enable",
        "cmd_quick_stop",
        "cmd_counter",
        "frames_rx",
        "decode_errors",
        "overruns",
    ]
    .iter()
    .map(|n| ints(n))
    .collect::<Result<_, _>>()?;
    let cols_f: Vec<Vec<f64>> = [
        "airspeed_mps",
        "target_airspeed_mps",
        "drive_speed_rev_per_s",
        "cylinder_angle_rad",
        "gust_frequency_hz",
        "cmd_speed_rev_per_s",
    ]
    .iter()
    .map(|n| f64s(n))
    .collect::<Result<_, _>>()?;
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let st = word("state", state[k])?;
        let ph = word("phase", phase[k])?;
        let tr = word("trip", trip[k])?;
        let u8_of = |name: &str, v: i64| narrow(name, v, 255).map(|v| v as u8);
        let mut rec = TickRecord {
            tick: tick[k] as u64,
            time_ns: time_ns[k] as u64,
            state: serde_json::from_str(st).map_err(|_| parse("state", st))?,
            phase: serde_json::from_str(ph).map_err(|_| parse("phase", ph))?,
            segment: narrow("segment", segment[k], i64::from(u32::MAX))? as u32,
            recording: narrow("recording", recording[k], 1)? == 1,
            trip: serde_json::from_str(tr).map_err(|_| parse("trip", tr))?,
            saturated_mask: u8_of("saturated_mask", cols_i[0][k])?,
            fault_mask: u8_of("fault_mask", cols_i[1][k])?,
            airspeed_mps: cols_f[0][k],
            target_airspeed_mps: cols_f[1][k],
            drive_speed_rev_per_s: cols_f[2][k],
            cylinder_angle_rad: cols_f[3][k],
            drive_state: u8_of("drive_state", cols_i[2][k])?,
            gust_frequency_hz: cols_f[4][k],
            cmd_enable: narrow("cmd_enable", cols_i[3][k], 1)? == 1,
            cmd_quick_stop: narrow("cmd_quick_stop", cols_i[4][k], 1)? == 1,
            cmd_speed_rev_per_s: cols_f[5][k],
            cmd_counter: u8_of("cmd_counter", cols_i[5][k])?,
            frames_rx: narrow("frames_rx", cols_i[6][k], 0xFFFF)? as u16,
            decode_errors: narrow("decode_errors", cols_i[7][k], 0xFFFF)? as u16,
            overruns: narrow("overruns", cols_i[8][k], i64::from(u32::MAX))? as u32,
            ..TickRecord::default()
        };
        for c in 0..N_CHANNELS {
            rec.values[c] = values[c][k];
            rec.sample_age_ticks[c] =
                narrow("sample_age_ticks", ages[c][k], i64::from(u32::MAX))? as u32;
        }
        out.push(rec);
    }
    Ok(out)
}

/// The frames of a frames block, by tick: `(tick, [(time_ns, frame)])`, ticks without
/// frames left out (as v2 logged no message for them).
pub fn unpack_frames(b: &Block) -> Result<Vec<TickFrames>, BlockError> {
    let n = b.count as usize;
    let per_tick = b.column("frames").and_then(|c| c.to_ints(n))?;
    let total = per_tick.iter().try_fold(0usize, |acc, &k| {
        usize::try_from(k)
            .ok()
            .and_then(|k| acc.checked_add(k))
            .filter(|&t| t <= 1 << 20)
    });
    let total = total.ok_or_else(|| BlockError::Column {
        column: "frames".into(),
        what: "negative or implausibly many frames".into(),
    })?;
    let col = |name: &str| b.column(name).and_then(|c| c.to_ints(total));
    let (offsets, ids, dlcs) = (col("offset")?, col("id")?, col("dlc")?);
    let unit = b
        .column("time_unit_ns")
        .and_then(|c| c.to_ints(1))?
        .first()
        .copied()
        .filter(|&u| u >= 1)
        .ok_or_else(|| BlockError::Column {
            column: "time_unit_ns".into(),
            what: "expected one positive unit".into(),
        })? as u64;
    let data = &b.column("data")?.bytes;
    let bad = |column: &str, what: String| BlockError::Column {
        column: column.into(),
        what,
    };
    let mut frames: Vec<(u16, usize, [u8; 8])> = Vec::with_capacity(total);
    for j in 0..total {
        let id = u16::try_from(ids[j])
            .ok()
            .filter(|&id| id <= gustrig_frames::raw::MAX_STANDARD_ID)
            .ok_or_else(|| bad("id", format!("frame {j}: {} is not an 11-bit id", ids[j])))?;
        let dlc = usize::try_from(dlcs[j])
            .ok()
            .filter(|&d| d <= 8)
            .ok_or_else(|| bad("dlc", format!("frame {j}: {} is not 0..=8", dlcs[j])))?;
        frames.push((id, dlc, [0; 8]));
    }
    let mut at = 0usize;
    let mut prev: Vec<(u16, [u8; 8])> = Vec::new();
    for pos in 0..8 {
        prev.clear();
        for (id, dlc, bytes) in frames.iter_mut() {
            if pos >= *dlc {
                continue;
            }
            let d = *data
                .get(at)
                .ok_or_else(|| bad("data", format!("{} bytes, more needed", data.len())))?;
            at += 1;
            let p = previous_bytes(&mut prev, *id);
            bytes[pos] = d.wrapping_add(p[pos]);
            p[pos] = bytes[pos];
        }
    }
    if at != data.len() {
        return Err(bad("data", format!("{} bytes, {at} used", data.len())));
    }
    let mut out = Vec::new();
    let mut j = 0usize;
    for (i, &k) in per_tick.iter().enumerate() {
        let tick = b.first_tick.wrapping_add(i as u64);
        let mut fs = Vec::with_capacity(k as usize);
        for _ in 0..k {
            let (id, dlc, bytes) = frames[j];
            let t = ((tick.wrapping_mul(TICK_NS) / unit).wrapping_add_signed(offsets[j]))
                .wrapping_mul(unit);
            let f = RawFrame::new(id, &bytes[..dlc])
                .map_err(|e| bad("data", format!("frame {j}: {e}")))?;
            fs.push((t, f));
            j += 1;
        }
        if !fs.is_empty() {
            out.push((tick, fs));
        }
    }
    Ok(out)
}

/// A prediction as a v3 block stores it, with the measured values of its tick (from which
/// its residual is computed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StoredPrediction {
    pub tick: u64,
    pub time_ns: u64,
    pub predicted: [f32; PREDICTED_CHANNELS],
    pub gust_angle_rad: f32,
    pub late: bool,
    pub measured: [f64; PREDICTED_CHANNELS],
}

impl StoredPrediction {
    /// The per-tick record v3 unpacks to.
    pub fn json(&self) -> Result<Vec<u8>, BlockError> {
        let mut json = Vec::with_capacity(200);
        v3_prediction_json(
            &mut json,
            self.tick,
            &self.predicted,
            self.gust_angle_rad,
            self.late,
            &self.measured,
        )
        .map_err(|e| BlockError::Column {
            column: "predicted".into(),
            what: e.to_string(),
        })?;
        Ok(json)
    }
}

/// The predictions of a prediction block (`ticks`: the records of the same range, for the
/// measured values and times).
pub fn unpack_prediction_values(
    b: &Block,
    ticks: &[TickRecord],
) -> Result<Vec<StoredPrediction>, BlockError> {
    let n = b.count as usize;
    let ints = |name: &str| b.column(name).and_then(|c| c.to_ints(n));
    let (present, late) = (ints("present")?, ints("late")?);
    let mut predicted = Vec::with_capacity(PREDICTED_CHANNELS);
    for c in 0..PREDICTED_CHANNELS {
        predicted.push(ints(&format!("predicted.{c}"))?);
    }
    let gust = ints("gust_angle_rad")?;
    let first = ticks.first().map_or(0, |r| r.tick);
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        if present[k] == 0 {
            continue;
        }
        let tick = b.first_tick.wrapping_add(k as u64);
        let rec = tick
            .checked_sub(first)
            .and_then(|i| ticks.get(usize::try_from(i).ok()?))
            .filter(|r| r.tick == tick)
            .ok_or_else(|| BlockError::Column {
                column: "present".into(),
                what: format!("a prediction for tick {tick}, which has no tick record"),
            })?;
        out.push(StoredPrediction {
            tick,
            time_ns: rec.time_ns,
            predicted: std::array::from_fn(|c| v3_value(c, predicted[c][k])),
            gust_angle_rad: v3_value(PREDICTED_CHANNELS, gust[k]),
            late: late[k] != 0,
            measured: std::array::from_fn(|c| rec.values[c]),
        });
    }
    Ok(out)
}

/// The per-tick prediction records of a prediction block, as v3 spells them.
pub fn unpack_predictions(
    b: &Block,
    ticks: &[TickRecord],
) -> Result<Vec<(u64, Vec<u8>)>, BlockError> {
    unpack_prediction_values(b, ticks)?
        .iter()
        .map(|p| Ok((p.time_ns, p.json()?)))
        .collect()
}

/// The v2-form messages of one tick's frames.
pub fn frames_message(frames: &[(u64, RawFrame)]) -> Vec<u8> {
    can_frames_json(frames.iter().map(|(t, f)| (*t, f)))
}

#[cfg(test)]
mod tests;
