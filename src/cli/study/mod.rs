//! `gustrig study KIND --rig FILE --out DIR`: the paper's computations with the model alone,
//! as lists of independent cases run in parallel (rayon), optionally one shard of a larger
//! campaign (`--shard I/N`, joined by `gustrig study merge`), written as CSV, PNG, SVG,
//! `summary.json` (with the paper's stated numbers beside ours) and `cases.json`.

mod args;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context as _, anyhow};
use clap::Parser;
use gustrig_config::{RigConfig, SupportSelect};
use serde_json::{Value, json};

use crate::progress::Progress;
pub use args::StudyCommand;
use args::{HarmonicArgs, MergeArgs, RunArgs};
use gustrig_study::cases::Context;
use gustrig_study::{emit, record, render, spec};
use record::{CaseRecord, CasesFile};
use spec::{Case, FORMAT_VERSION, RigIdentity, Spec, Study, fnv1a_hex};

use crate::exit::{CmdResult, Failure, bad_input, runtime};
use crate::rig_args::{DampingArg, apply_damping};

pub fn run(c: StudyCommand) -> CmdResult {
    let Some(run) = args::run_args(&c) else {
        return match c {
            StudyCommand::Merge(m) => merge(m),
            _ => Err(runtime(anyhow!("study: no arguments"))),
        };
    };
    let threads = check_threads(run.threads)?;
    let (spec, ctx) = build(&c, &run.rig, run.damping)?;
    if let (Some(e), Some(n)) = (run.emit, run.shards) {
        return emit_campaign(&spec, run, e.into(), n);
    }
    if let Some(s) = run.shard
        && let Some(done) = complete_shard(&run.out, &spec, s)
    {
        println!("{done}");
        return Ok(());
    }
    let all = spec.cases();
    let mine: Vec<(usize, Case)> = all
        .into_iter()
        .enumerate()
        .filter(|(i, _)| run.shard.is_none_or(|s| s.owns(*i)))
        .collect();
    create_dir(&run.out)?;
    let t0 = Instant::now();
    let records = execute(&spec, &ctx, &mine, threads)?;
    let wall_s = t0.elapsed().as_secs_f64();
    let file = CasesFile::new(spec, run.shard, records);
    let summary = match run.shard {
        Some(_) => render::write_shard(&run.out, &file),
        None => render::write_complete(&run.out, &file),
    }
    .map_err(runtime)?;
    report(&file, &summary, &run.out, wall_s, mine.len(), run.threads);
    finish(&file)
}

/// `--emit`: the scripts, and the line that submits them.
fn emit_campaign(spec: &Spec, run: &RunArgs, e: emit::Emit, shards: usize) -> CmdResult {
    create_dir(&run.out)?;
    let abs = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let args: Vec<std::ffi::OsString> = std::env::args_os().skip(1).collect();
    let study_id = spec.study_id();
    let c = emit::Campaign {
        exe: std::env::current_exe()
            .map(|p| abs(&p))
            .map_err(|e| runtime(anyhow!("--emit: this program's path: {e}")))?,
        workdir: std::env::current_dir()
            .map_err(|e| runtime(anyhow!("--emit: the working directory: {e}")))?,
        args: &args,
        kind: spec.study.kind(),
        study_id: &study_id,
        shards,
        out: abs(&run.out),
        threads: run.threads,
    };
    let submit = emit::write(&c, e).map_err(bad_input)?;
    println!(
        "study {} ({}): {shards} shards written as {e:?} jobs under {}
  submit with: {submit}",
        c.kind,
        study_id,
        c.out.display()
    );
    Ok(())
}

/// A retried shard whose complete output is already there (same study, same shard, every
/// case it owns, none failed) is not run again: the reason, or None to run it.
fn complete_shard(out: &Path, spec: &Spec, s: record::Shard) -> Option<String> {
    let f = record::read(out).ok()?;
    let owned = (0..f.total_cases).filter(|i| s.owns(*i)).count();
    (f.study_id == spec.study_id()
        && f.shard == Some(s)
        && f.cases.len() == owned
        && f.failed().is_empty())
    .then(|| {
        format!(
            "study {}: shard {s} of study {} is already complete in {} ({owned} cases); skipped              (remove the directory to run it again)",
            spec.study.kind(),
            f.study_id,
            out.display()
        )
    })
}

/// The spec and run context of a study command: the rig is read here and nowhere later.
fn build(
    c: &StudyCommand,
    rig: &Path,
    damping: Option<DampingArg>,
) -> Result<(Spec, Context), Failure> {
    let cfg = RigConfig::load(rig).map_err(bad_input)?;
    let params = |sel: &SupportSelect| {
        let mut p = cfg.model_params(sel).map_err(bad_input)?;
        apply_damping(&mut p, damping);
        Ok::<_, Failure>(p)
    };
    let default = params(&SupportSelect::Default)?;
    let (study, sel) = args::study(c, &cfg, &default)?;
    let base = match sel {
        SupportSelect::Default => default,
        other => params(&other)?,
    };
    let calibration = cfg.gust_calibration();
    let hash =
        |v: Result<String, serde_json::Error>| v.map(|s| fnv1a_hex(s.as_bytes())).map_err(runtime);
    let spec = Spec {
        format_version: FORMAT_VERSION,
        rig: RigIdentity {
            name: cfg.rig.name.clone(),
            model_params_fnv1a: hash(serde_json::to_string(&base))?,
            gust_calibration_fnv1a: hash(serde_json::to_string(&calibration))?,
        },
        study,
    };
    Ok((spec, Context { base, calibration }))
}

fn check_threads(t: Option<usize>) -> Result<Option<usize>, Failure> {
    match t {
        Some(n) if n == 0 || n > 1024 => Err(bad_input(anyhow!(
            "--threads {n}: expected a thread count in [1, 1024]"
        ))),
        other => Ok(other),
    }
}

fn create_dir(dir: &Path) -> Result<(), Failure> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("--out {}: cannot create the directory", dir.display()))
        .map_err(bad_input)
}

/// Runs the cases with the stderr bar.
fn execute(
    spec: &Spec,
    ctx: &Context,
    cases: &[(usize, Case)],
    threads: Option<usize>,
) -> Result<Vec<CaseRecord>, Failure> {
    let progress = Progress::new(
        &format!("study {}", spec.study.kind()),
        cases.len(),
        "cases",
    );
    let records =
        gustrig_study::execute(spec, ctx, cases, threads, &|| progress.tick()).map_err(runtime)?;
    progress.finish();
    Ok(records)
}

fn merge(a: MergeArgs) -> CmdResult {
    let out = canonical_or_self(&a.out);
    let mut inputs = Vec::with_capacity(a.dirs.len());
    for d in &a.dirs {
        if canonical_or_self(d) == out {
            return Err(bad_input(anyhow!(
                "--out {}: is also an input directory; merge into a new directory",
                a.out.display()
            )));
        }
        // A shard that never ran (or died before writing) is a gap the merge names, so
        // the array's merge job says which indices to resubmit.
        if !d.join(record::CASES_FILE).exists() {
            eprintln!(
                "study merge: {}: no {} (a shard that did not run or finish)",
                d.display(),
                record::CASES_FILE
            );
            continue;
        }
        inputs.push((d.clone(), record::read(d).map_err(bad_input)?));
    }
    if inputs.is_empty() {
        return Err(bad_input(anyhow!(
            "study merge: none of the {} directories holds a {} (expected the --out directories of `gustrig study --shard` runs)",
            a.dirs.len(),
            record::CASES_FILE
        )));
    }
    let merged = record::merge(inputs).map_err(bad_input)?;
    create_dir(&a.out)?;
    let summary = render::write_complete(&a.out, &merged).map_err(runtime)?;
    report(&merged, &summary, &a.out, f64::NAN, 0, None);
    finish(&merged)
}

fn canonical_or_self(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}

/// Failed cases are in the outputs (as gaps and in the summary) but the run is not a success.
fn finish(f: &CasesFile) -> CmdResult {
    let failed = f.failed();
    match failed.first() {
        None => Ok(()),
        Some(first) => Err(runtime(anyhow!(
            "{} of {} cases failed (first: case {} {}: {}); see summary.json",
            failed.len(),
            f.cases.len(),
            first.index,
            first.label,
            first.error.as_deref().unwrap_or("")
        ))),
    }
}

/// What ran, where it went and the paper-vs-ours rows, on stdout. Write errors (a closed
/// pipe) are ignored: the outputs are already on disk.
fn report(
    f: &CasesFile,
    summary: &Value,
    out: &Path,
    wall_s: f64,
    ran: usize,
    threads: Option<usize>,
) {
    let kind = f.spec.study.kind();
    let threads = threads.unwrap_or_else(rayon::current_num_threads);
    let mut text = match f.shard {
        Some(s) => format!(
            "study {kind}: shard {s}, {ran} of {} cases in {wall_s:.2} s on {threads} threads -> {}\n",
            f.total_cases,
            out.display()
        ),
        None if wall_s.is_finite() => format!(
            "study {kind} ({}): {} cases in {wall_s:.2} s on {threads} threads -> {}\n",
            f.spec.study.figures(),
            f.total_cases,
            out.display()
        ),
        None => format!(
            "study {kind} ({}): merged {} cases -> {}\n",
            f.spec.study.figures(),
            f.total_cases,
            out.display()
        ),
    };
    if let Some(rows) = summary["comparison"].as_array() {
        if !rows.is_empty() {
            text.push_str("  paper vs this model:\n");
        }
        for r in rows {
            text.push_str(&format!(
                "    {}: paper {}; ours {}\n",
                r["quantity"].as_str().unwrap_or(""),
                r["paper"].as_str().unwrap_or(""),
                r["ours"].as_str().unwrap_or("")
            ));
        }
    }
    if f.shard.is_some() {
        text.push_str("  join the shards with: gustrig study merge DIR... --out DIR\n");
    }
    let _ = std::io::stdout().lock().write_all(text.as_bytes());
}

/// `gustrig bench study`: the default harmonic FRF (40 frequencies, 10 s settle + 4 s record
/// each) timed end to end, cases and outputs separately.
pub fn bench(rig: &Path, threads: Option<usize>, as_json: bool) -> CmdResult {
    #[derive(Debug, Parser)]
    struct Defaults {
        #[command(flatten)]
        harmonic: HarmonicArgs,
    }
    let threads = check_threads(threads)?;
    let defaults = Defaults::try_parse_from(["bench"]).map_err(runtime)?;
    let cmd = StudyCommand::HarmonicFrf {
        run: RunArgs {
            rig: rig.to_path_buf(),
            damping: None,
            out: PathBuf::new(),
            shard: None,
            threads,
            emit: None,
            shards: None,
        },
        harmonic: defaults.harmonic,
    };
    let (spec, ctx) = build(&cmd, rig, None)?;
    let Study::HarmonicFrf(h) = &spec.study else {
        return Err(runtime(anyhow!("bench: not a harmonic study")));
    };
    let steps_per_case = ((h.settle_s + h.record_s) / ctx.base.dt_s).round();
    let cases: Vec<(usize, Case)> = spec.cases().into_iter().enumerate().collect();
    let cpu0 = crate::bench::process_cpu_s();
    let t0 = Instant::now();
    let records = execute(&spec, &ctx, &cases, threads)?;
    let compute_s = t0.elapsed().as_secs_f64();
    let cpu_s = crate::bench::process_cpu_s().zip(cpu0).map(|(b, a)| b - a);
    let dir = std::env::temp_dir().join(format!("gustrig-bench-study-{}", std::process::id()));
    create_dir(&dir)?;
    let file = CasesFile::new(spec.clone(), None, records);
    let t1 = Instant::now();
    render::write_complete(&dir, &file).map_err(runtime)?;
    let outputs_s = t1.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&dir);
    finish(&file)?;
    let n = cases.len() as f64;
    let steps = n * steps_per_case;
    let used = threads.unwrap_or_else(rayon::current_num_threads);
    let v = json!({
        "study": "harmonic-frf",
        "cases": cases.len(),
        "model_time_s": n * (h.settle_s + h.record_s),
        "rk4_steps": steps,
        "threads": used,
        "compute_wall_s": compute_s,
        "outputs_wall_s": outputs_s,
        "total_wall_s": compute_s + outputs_s,
        // On a shared machine the workers may not get their cores: the CPU time shows the
        // cost of the work itself, the utilisation how much of the cores it got.
        "compute_cpu_s": cpu_s,
        "cpu_ns_per_step": cpu_s.map(|c| 1e9 * c / steps),
        "core_utilisation": cpu_s.map(|c| c / (compute_s * used as f64)),
    });
    if as_json {
        println!("{v}");
    } else {
        let cpu = cpu_s.map_or(String::new(), |c| {
            format!(
                "; cases used {c:.3} s of CPU ({:.0} ns per step, {:.0} % of {used} cores)",
                1e9 * c / steps,
                100.0 * c / (compute_s * used as f64)
            )
        });
        println!(
            "study harmonic-frf: {} cases, {:.0} s of model time ({:.3e} RK4 steps) on {used} threads: \
             cases {compute_s:.3} s + outputs {outputs_s:.3} s = {:.3} s wall{cpu}",
            cases.len(),
            n * (h.settle_s + h.record_s),
            steps,
            compute_s + outputs_s,
        );
    }
    Ok(())
}
