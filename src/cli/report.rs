//! `gustrig report SESSION.mcap --out DIR`: the arguments, the progress line and the files of
//! `gustrig-report`'s figures and index page; `gustrig report SESSIONS-DIR --out DIR`: each
//! session's report in `DIR/<session>/` and the campaign's summary page above them.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;

use crate::exit::{CmdResult, bad_input, runtime};

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// A finished session file (recover a damaged one first with `gustrig recover`), or a
    /// directory of them: a campaign (every `*.mcap` in it, in name order).
    pub session: PathBuf,
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// A model update's result (`gustrig calibrate model ... --json > FIT.json`): the report
    /// gets its section, parameters and residuals before and after, and where the fit leaves
    /// a misfit. A single session only.
    #[arg(long, value_name = "FIT.json")]
    pub model_fit: Option<PathBuf>,
}

/// Progress is worth printing only once reading takes noticeable time.
const PROGRESS_MIN_BYTES: u64 = 16 << 20;

pub fn run(a: ReportArgs) -> CmdResult {
    if a.session.is_dir() {
        if let Some(f) = &a.model_fit {
            return Err(bad_input(anyhow::anyhow!(
                "--model-fit {}: a campaign directory's report has no model-update section; \
                 give one session",
                f.display()
            )));
        }
        return campaign(&a.session, &a.out);
    }
    if !a.session.is_file() {
        return Err(bad_input(anyhow::anyhow!(
            "{}: no such file or directory",
            a.session.display()
        )));
    }
    let fit = a
        .model_fit
        .as_deref()
        .map(gustrig_report::read_model_fit)
        .transpose()
        .map_err(bad_input)?;
    let (session, figures) = one(&a.session, &a.out, fit.as_ref())?;
    println!(
        "report: {figures} figures for {} points in {}",
        session.points.len(),
        a.out.join("index.html").display()
    );
    Ok(())
}

/// One session's report into `out`; the loaded session (for a campaign's summary) and the
/// number of figures written.
fn one(
    path: &Path,
    out: &Path,
    fit: Option<&gustrig_report::ModelFit>,
) -> Result<(gustrig_report::Session, usize), crate::exit::Failure> {
    let mut progress = Progress::new(path);
    let session = gustrig_report::load(path, &mut |done, total| progress.update(done, total))
        .map_err(bad_input)?;
    progress.finish();
    create(out)?;
    let curve = crate::report_curve::model_curve(path, &session);
    if let Some(c) = &curve {
        write(
            &out.join("frequency_response_model.csv"),
            &crate::report_curve::curve_csv(c),
        )?;
    }
    let mut figs = gustrig_report::build_with_curve(&session, curve.as_ref());
    let mut sections = Vec::new();
    if let Some(fit) = fit {
        figs.extend(gustrig_report::model_update::figures(fit));
        sections.push(gustrig_report::model_update::section(fit));
    }
    let mut written = Vec::new();
    for (i, f) in figs.iter().enumerate() {
        if progress.shown {
            eprintln!("rendering {} ({}/{})", f.figure.stem, i + 1, figs.len());
        }
        f.figure.render(out).map_err(runtime)?;
        write(&out.join(format!("{}.csv", f.figure.stem)), &f.csv)?;
        written.push(f);
    }
    write(
        &out.join("index.html"),
        &gustrig_report::index(path, &session, &written, &sections),
    )?;
    Ok((session, written.len()))
}

fn create(dir: &Path) -> CmdResult {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("creating {}", dir.display()))
        .map_err(runtime)
}

/// Every session's report under `out/<session>/` and the summary page in `out`. A session
/// that cannot be reported is named on the page and fails the command after the rest.
fn campaign(dir: &Path, out: &Path) -> CmdResult {
    use gustrig_report::campaign;
    let paths = crate::campaign_table::sessions_in(dir)?;
    create(out)?;
    let mut summaries = Vec::new();
    let mut failed: Vec<(String, String)> = Vec::new();
    for p in &paths {
        let name = crate::campaign_table::file_name(p);
        let stem = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| name.clone());
        match one(p, &out.join(&stem), None) {
            Ok((s, _)) => summaries.push(campaign::summarize(p, &stem, &s)),
            Err(e) => failed.push((name, e.to_string())),
        }
    }
    let figs: Vec<gustrig_report::Built> = campaign::frequency_responses(&summaries)
        .into_iter()
        .collect();
    for f in &figs {
        f.figure.render(out).map_err(runtime)?;
        write(&out.join(format!("{}.csv", f.figure.stem)), &f.csv)?;
    }
    write(&out.join("campaign.csv"), &campaign::rows_csv(&summaries))?;
    let refs: Vec<&gustrig_report::Built> = figs.iter().collect();
    write(
        &out.join("index.html"),
        &campaign::index(dir, &summaries, &failed, &refs),
    )?;
    println!(
        "report: campaign of {} sessions ({} points) in {}",
        summaries.len(),
        summaries.iter().map(|s| s.points.len()).sum::<usize>(),
        out.join("index.html").display()
    );
    match failed.first() {
        None => Ok(()),
        Some((name, why)) => Err(runtime(anyhow::anyhow!(
            "{} of {} sessions have no report (first: {name}: {why}); the summary names them",
            failed.len(),
            paths.len()
        ))),
    }
}

fn write(path: &Path, text: &str) -> CmdResult {
    std::fs::write(path, text)
        .with_context(|| format!("writing {}", path.display()))
        .map_err(runtime)
}

/// A percent line on stderr for long files: rewritten in place on a terminal, a line per
/// 10 % otherwise (logs stay short).
struct Progress {
    name: String,
    last: Option<u64>,
    shown: bool,
    tty: bool,
}

impl Progress {
    fn new(path: &Path) -> Self {
        Self {
            name: path.display().to_string(),
            last: None,
            shown: false,
            tty: std::io::stderr().is_terminal(),
        }
    }

    fn update(&mut self, done: u64, total: u64) {
        if total < PROGRESS_MIN_BYTES {
            return;
        }
        let pct = done * 100 / total.max(1);
        let step = if self.tty { 1 } else { 10 };
        if self.last.is_some_and(|l| pct < l + step) {
            return;
        }
        self.last = Some(pct);
        self.shown = true;
        let mut err = std::io::stderr();
        if self.tty {
            let _ = write!(err, "\rreading {}: {pct:3}%", self.name);
            let _ = err.flush();
        } else {
            let _ = writeln!(err, "reading {}: {pct:3}%", self.name);
        }
    }

    fn finish(&self) {
        if self.shown && self.tty {
            eprintln!();
        }
    }
}
