//! `gustrig replay`: feeds a session's logged CAN frames, bus events and operator commands
//! through the same control step and predictor on a virtual clock. `--verify` demands the
//! recomputed TickRecords equal the logged ones bit for bit, and the predictions too when the
//! session's model numerics are this build's (`verify.rs`); `--rig` swaps the model
//! parameters and reports old prediction, new prediction and measurement per point.

mod campaign;
mod inputs;
mod verify;

pub(crate) use inputs::StepInputs;
pub(crate) use inputs::attached;

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Context, anyhow};
use clap::Args;
use gustrig_config::RigConfig;
use gustrig_control::Controller;
use gustrig_frames::RawFrame;
use gustrig_session::blocks::{BlockMessage, Packer};
use gustrig_session::prediction_record::write_prediction_json;
use gustrig_telemetry::{SessionInfo, SessionWriter, Topic, schema_version_of};
use serde_json::Value;

use crate::exit::{CmdResult, Failure, bad_input, runtime};
use inputs::frames_of;
use verify::{PredictionCheck, PredictionDiff, first_difference, prediction_check};

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct ReplayArgs {
    #[command(subcommand)]
    pub merge: Option<campaign::MergeCommand>,
    /// Session log written by `gustrig run`, or a directory of them (a campaign: each
    /// `*.mcap` in it, in name order, with `--rig`, into one `--table`).
    #[arg(required = true)]
    pub session: Option<PathBuf>,
    /// Re-run the predictor with this rig description instead of the logged one.
    #[arg(long, value_name = "FILE")]
    pub rig: Option<PathBuf>,
    /// Require bit-exact TickRecords (exit 1 naming the first differing tick), and bit-exact
    /// predictions when the session records this build's model numerics; otherwise report
    /// the largest prediction difference per channel and why bits were not compared.
    #[arg(long)]
    pub verify: bool,
    /// Write the replayed session (with the new predictions) here.
    #[arg(long, value_name = "NEW.mcap")]
    pub out: Option<PathBuf>,
    /// Replace an existing --out or --table file (never a session or the --rig file).
    #[arg(long)]
    pub force: bool,
    /// A campaign directory: replay only shard I of N of its sessions (index % N == I, in
    /// name order); `auto` takes it from SLURM_ARRAY_TASK_ID/_COUNT or a Kubernetes
    /// JOB_COMPLETION_INDEX with JOB_COMPLETIONS. Join the shards' tables with
    /// `gustrig replay merge`.
    #[arg(long, value_name = "I/N|auto", value_parser = gustrig_study::record::parse_shard)]
    pub shard: Option<gustrig_study::record::Shard>,
    /// A campaign directory: write the per-session, per-point RMS table here (JSON).
    #[arg(long, value_name = "TABLE.json")]
    pub table: Option<PathBuf>,
}

/// One session's replay: what was compared and, per recorded point, the RMS (about zero) of
/// measured, logged-predicted and newly predicted values per channel.
struct Replayed {
    ticks: usize,
    check: PredictionCheck,
    totals: PredictionTotals,
    points: Vec<PointRms>,
}

struct PointRms {
    segment: u32,
    label: String,
    samples: u64,
    /// Per channel: measured, logged prediction, new prediction.
    rms: [[f64; 3]; 5],
}

/// The tick a logged message belongs to.
#[derive(Debug, serde::Deserialize)]
struct TickOf {
    tick: u64,
}

/// The predicted values of a logged prediction.
#[derive(Debug, serde::Deserialize)]
struct LoggedPredicted {
    predicted: Vec<f64>,
}

pub fn run(a: ReplayArgs) -> CmdResult {
    if let Some(m) = a.merge {
        return campaign::merge(m);
    }
    let Some(session) = a.session.clone() else {
        return Err(bad_input(anyhow!(
            "replay: expected a session file or a directory of them"
        )));
    };
    if session.is_dir() {
        return campaign::run(&a, &session);
    }
    for (flag, given) in [
        ("--shard", a.shard.is_some()),
        ("--table", a.table.is_some()),
    ] {
        if given {
            return Err(bad_input(anyhow!(
                "{flag}: only for a directory of sessions ({} is a file)",
                session.display()
            )));
        }
    }
    if let Some(out) = &a.out {
        let mut inputs = vec![("the session", session.as_path())];
        if let Some(r) = &a.rig {
            inputs.push(("--rig", r.as_path()));
        }
        crate::outputs::guard("--out", out, &inputs, a.force)?;
    }
    let r = replay(&a, &session)?;
    let PredictionTotals {
        diff,
        compared,
        unlogged,
        ..
    } = &r.totals;
    let (compared, unlogged) = (*compared, *unlogged);
    let name = session.display();
    if a.verify {
        // A check that compared nothing proves nothing.
        if compared == 0 && r.ticks > 0 {
            return Err(Failure::Runtime(anyhow!(
                "replay cannot verify {name}: its {} ticks have no logged prediction to \
                 compare with",
                r.ticks
            )));
        }
        let skipped = if unlogged > 0 {
            format!(" ({unlogged} ticks had no logged prediction)")
        } else {
            String::new()
        };
        match &r.check {
            PredictionCheck::Bitwise => println!(
                "replay verified: {} TickRecords and {compared} predictions identical to the \
                 log, bit for bit{skipped}",
                r.ticks
            ),
            PredictionCheck::Closeness(why) => {
                println!(
                    "replay verified: {} TickRecords identical to the log, bit for bit; \
                     {compared} predictions compared{skipped}",
                    r.ticks
                );
                println!(
                    "predictions not compared bit for bit: {why}; another model numerics may \
                     legitimately differ in the last bits"
                );
                println!("{}", diff.report(&gustrig_control::record::CHANNELS));
            }
        }
        return Ok(());
    }
    println!(
        "per point RMS (about zero) per channel: measured | logged prediction | new prediction"
    );
    let names = gustrig_control::record::CHANNELS;
    for p in &r.points {
        println!("{}", p.label);
        for (c, a3) in p.rms.iter().enumerate() {
            println!(
                "  {:<26} {:>11.4e} | {:>11.4e} | {:>11.4e}",
                names[c], a3[0], a3[1], a3[2]
            );
        }
    }
    Ok(())
}

/// Replays `session` with `a`'s options (`--rig`, `--verify`, `--out`); the caller has
/// checked the output path.
fn replay(a: &ReplayArgs, session: &std::path::Path) -> Result<Replayed, Failure> {
    let s = gustrig_session::read_session_records(session).map_err(bad_input)?;
    let name = session.display().to_string();
    let inputs = StepInputs::read(&s, &name)?;
    let plan = &inputs.plan;
    let logged_cfg = attached(&s, &name, "rig.toml", RigConfig::from_toml_str)?;
    let cfg = match &a.rig {
        Some(p) => RigConfig::load(p).map_err(bad_input)?,
        None => logged_cfg,
    };
    if a.verify && a.rig.is_some() {
        return Err(bad_input(anyhow!(
            "--verify compares with the logged model: drop --rig"
        )));
    }

    let ticks = s.topic(Topic::Tick.name());
    // The sent frames are outputs: read only to be rewritten.
    // Real-clock runs took each tick's samples when its SYNC went out: the predictor is fed
    // those times, read from the logged SYNC frames.
    let sync_timed = s
        .metadata
        .get(gustrig_session::PREDICTOR_TIME_KEY)
        .map(String::as_str)
        == Some(gustrig_session::PREDICTOR_TIME_SYNC);
    let tx_logged = if a.out.is_some() || sync_timed {
        frames_of(&s, Topic::CanTx, &name)?
    } else {
        BTreeMap::new()
    };
    let sample_times: BTreeMap<u64, u64> = if sync_timed {
        tx_logged
            .iter()
            .filter_map(|(k, fs)| {
                fs.iter()
                    .find(|(_, f)| f.id() == gustrig_frames::id::SYNC)
                    .map(|(t, _)| (*k, *t))
            })
            .collect()
    } else {
        BTreeMap::new()
    };
    let logged_version = schema_version_of(&s.metadata);
    // Predictions by tick: a real-clock run may have dropped some (flagged, not waited for).
    let mut logged_pred: BTreeMap<u64, &Vec<u8>> = BTreeMap::new();
    for (_, d) in s.topic(Topic::Prediction.name()) {
        if let Ok(t) = serde_json::from_slice::<TickOf>(d) {
            logged_pred.insert(t.tick, d);
        }
    }

    let mut controller = Controller::new(plan, inputs.limits.clone());
    let predictor = gustrig_session::predictor_for(&cfg, plan).map_err(bad_input)?;
    let writer = match &a.out {
        Some(p) => {
            // The replayed session starts when the recorded one did (log times stay
            // comparable); before v4 log time was session time.
            let origin = gustrig_telemetry::log_time_origin_of(&s.metadata);
            let mut info = SessionInfo::starting_at(origin);
            info.entries.extend(s.metadata.clone());
            info.entries.insert("replayed_from".into(), name.clone());
            let (k, v) = gustrig_session::blocks::signal_channels_entry();
            info.entries.insert(k, v);
            // The predictions in the new file are this build's.
            info.entries.insert(
                gustrig_session::MODEL_NUMERICS_KEY.into(),
                gustrig_model::numerics_identity(),
            );
            let mut w = SessionWriter::create(p, &info).map_err(runtime)?;
            // The original attachments stay as they were (so the new file still verifies
            // against the recorded rig); the override rides along beside them.
            for (n, d) in &s.attachments {
                w.attach(n, s.media_type_of(n), d).map_err(runtime)?;
            }
            if let Some(r) = &a.rig {
                let text = std::fs::read(r).map_err(bad_input)?;
                w.attach("rig-override.toml", "application/toml", &text)
                    .map_err(runtime)?;
            }
            // Events first, as a run logs them ahead of the blocks of their ticks; the frames
            // are packed with the replayed records, in this build's schema.
            for topic in [Topic::Event, Topic::PointResult] {
                for (t, d) in s.topic(topic.name()) {
                    w.write(topic, t.saturating_sub(origin), d)
                        .map_err(runtime)?;
                }
            }
            Some(w)
        }
        None => None,
    };
    let check = prediction_check(&s.metadata);
    // Two threads: this one re-simulates the controller and checks its records; the other
    // re-runs the predictor (the costlier model) on the records as they come, checks and
    // writes. On two cores they overlap; the order of everything written is unchanged.
    // Jobs travel in batches: one channel operation per tick costs more in wake-ups than
    // the work it hands over.
    let (job_tx, job_rx) = std::sync::mpsc::sync_channel::<Vec<PredictionJob>>(16);
    let (controller_result, predictor_result) = std::thread::scope(|scope| {
        let stage = PredictionStage {
            verify: a.verify,
            check: &check,
            logged_pred: &logged_pred,
            logged_version,
            rx: &inputs.rx,
            tx: &tx_logged,
            sample_times: &sample_times,
        };
        let handle = scope.spawn(move || stage.run(job_rx, predictor, writer));
        let mut result = Ok(());
        let mut batch = Vec::with_capacity(JOB_BATCH);
        let mut rec_buf = Vec::with_capacity(1024);
        for (i, (t, logged)) in ticks.iter().enumerate() {
            let k = i as u64;
            let out = controller.step(&inputs.tick(k));
            // One buffer for the comparison, reused: the record itself travels to be written.
            rec_buf.clear();
            if let Err(e) = serde_json::to_writer(&mut rec_buf, &out.record) {
                result = Err(runtime(e));
                break;
            }
            let rec_json = &rec_buf;
            if a.verify && rec_json != logged {
                let (x, y): (Value, Value) = (
                    serde_json::from_slice(logged).unwrap_or(Value::Null),
                    serde_json::from_slice(rec_json).unwrap_or(Value::Null),
                );
                result = Err(Failure::Runtime(anyhow!(
                    "replay differs at tick {k} ({} ns): TickRecord {}",
                    t,
                    first_difference(&x, &y)
                )));
                break;
            }
            let job = PredictionJob {
                k,
                t: *t,
                rec: out.record,
            };
            batch.push(job);
            if batch.len() == JOB_BATCH {
                let full = std::mem::replace(&mut batch, Vec::with_capacity(JOB_BATCH));
                if job_tx.send(full).is_err() {
                    // The predictor stage stopped on an error; it reports it below.
                    break;
                }
            }
        }
        if result.is_ok() {
            let _ = job_tx.send(batch);
        }
        drop(job_tx);
        let stage_result = handle
            .join()
            .unwrap_or_else(|_| Err(runtime(anyhow!("the replay predictor thread panicked"))));
        (result, stage_result)
    });
    controller_result?;
    let totals = predictor_result?;
    let points = totals
        .rms
        .iter()
        .map(|(seg, acc)| {
            let samples = totals.n_rec.get(seg).copied().unwrap_or(0);
            let n = samples.max(1) as f64;
            let label = plan
                .segments
                .get(*seg as usize)
                .map(|s| s.label.clone())
                .unwrap_or_else(|| "?".into());
            PointRms {
                segment: *seg,
                label,
                samples,
                rms: acc.map(|a3| a3.map(|v| (v / n).sqrt())),
            }
        })
        .collect();
    Ok(Replayed {
        ticks: ticks.len(),
        check,
        totals,
        points,
    })
}

const JOB_BATCH: usize = 256;

/// One replayed tick, handed to the prediction stage.
struct PredictionJob {
    k: u64,
    t: u64,
    rec: gustrig_control::TickRecord,
}

/// What the prediction stage accumulates: the closeness report and, per point, the sums of
/// squares of measured, logged-predicted and newly predicted values.
struct PredictionTotals {
    diff: PredictionDiff,
    /// Replayed predictions that had a logged one to compare with, and those that had none
    /// (a real-clock run may drop some, flagged in its log).
    compared: u64,
    unlogged: u64,
    rms: BTreeMap<u32, [[f64; 3]; 5]>,
    n_rec: BTreeMap<u32, u64>,
}

type FramesByTick = BTreeMap<u64, Vec<(u64, RawFrame)>>;

/// Tick `k`'s frames with their times, none when it had none.
fn frames_at(m: &FramesByTick, k: u64) -> impl Iterator<Item = (u64, &RawFrame)> {
    m.get(&k).into_iter().flatten().map(|(t, f)| (*t, f))
}

struct PredictionStage<'a> {
    verify: bool,
    check: &'a PredictionCheck,
    logged_pred: &'a BTreeMap<u64, &'a Vec<u8>>,
    logged_version: u32,
    /// The frames written with the replayed records by `--out`.
    rx: &'a FramesByTick,
    tx: &'a FramesByTick,
    /// Tick → when its samples were taken (real-clock sessions); else tick × period.
    sample_times: &'a BTreeMap<u64, u64>,
}

impl PredictionStage<'_> {
    fn run(
        self,
        jobs: std::sync::mpsc::Receiver<Vec<PredictionJob>>,
        mut predictor: gustrig_control::predictor::Predictor,
        mut writer: Option<SessionWriter>,
    ) -> Result<PredictionTotals, Failure> {
        let mut pred_buf = Vec::with_capacity(512);
        let mut packer = Packer::new();
        let mut blocks: Vec<BlockMessage> = Vec::with_capacity(4);
        let mut totals = PredictionTotals {
            diff: PredictionDiff::for_schema(self.logged_version),
            compared: 0,
            unlogged: 0,
            rms: BTreeMap::new(),
            n_rec: BTreeMap::new(),
        };
        for PredictionJob { k, t, rec } in jobs.into_iter().flatten() {
            let at = self.sample_times.get(&k).copied().unwrap_or(rec.time_ns);
            let pred = predictor.on_tick_at(&rec, at).map_err(runtime)?;
            // Compared in the logged session's encoding, written in this build's.
            pred_buf.clear();
            write_prediction_json(&mut pred_buf, &pred, self.logged_version, &rec.values)
                .map_err(runtime)?;
            let pred_json = &pred_buf;
            let logged_p = self.logged_pred.get(&k).copied();
            if logged_p.is_some() {
                totals.compared += 1;
            } else {
                totals.unlogged += 1;
            }
            if self.verify {
                if let (PredictionCheck::Closeness(_), Some(p)) = (self.check, logged_p) {
                    totals.diff.add(p, &pred);
                } else if logged_p.is_some_and(|p| p != pred_json) {
                    let x = logged_p
                        .and_then(|p| serde_json::from_slice(p).ok())
                        .unwrap_or(Value::Null);
                    let y: Value = serde_json::from_slice(pred_json).unwrap_or(Value::Null);
                    return Err(Failure::Runtime(anyhow!(
                        "replay differs at tick {k} ({t} ns): prediction {}",
                        first_difference(&x, &y)
                    )));
                }
            }
            if rec.recording {
                let old: Option<LoggedPredicted> =
                    logged_p.and_then(|p| serde_json::from_slice(p).ok());
                let acc = totals.rms.entry(rec.segment).or_insert([[0.0; 3]; 5]);
                *totals.n_rec.entry(rec.segment).or_default() += 1;
                for (c, a3) in acc.iter_mut().enumerate() {
                    let old_c = old
                        .as_ref()
                        .and_then(|v| v.predicted.get(c).copied())
                        .unwrap_or(0.0);
                    a3[0] += rec.values[c].powi(2);
                    a3[1] += old_c.powi(2);
                    a3[2] += pred.predicted[c].powi(2);
                }
            }
            if let Some(w) = writer.as_mut() {
                let (rx, tx) = (frames_at(self.rx, k), frames_at(self.tx, k));
                packer.push(&rec, rx, tx, Some(&pred), &mut blocks);
                for (topic, lt, data) in blocks.drain(..) {
                    w.write(topic, lt, &data).map_err(runtime)?;
                }
            }
        }
        if let Some(mut w) = writer {
            packer.finish(&mut blocks);
            for (topic, lt, data) in blocks.drain(..) {
                w.write(topic, lt, &data).map_err(runtime)?;
            }
            w.finish()
                .context("finishing the replayed session")
                .map_err(runtime)?;
        }
        Ok(totals)
    }
}
