//! `gustrig report SESSION.mcap --out DIR`: the arguments, the progress line and the files of
//! `gustrig-report`'s figures and index page.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;

use crate::exit::{CmdResult, bad_input, runtime};

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// A finished session file (recover a damaged one first with `gustrig recover`).
    pub session: PathBuf,
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
}

/// Progress is worth printing only once reading takes noticeable time.
const PROGRESS_MIN_BYTES: u64 = 16 << 20;

pub fn run(a: ReportArgs) -> CmdResult {
    if !a.session.is_file() {
        return Err(bad_input(anyhow::anyhow!(
            "{}: no such file",
            a.session.display()
        )));
    }
    let mut progress = Progress::new(&a.session);
    let session = gustrig_report::load(&a.session, &mut |done, total| progress.update(done, total))
        .map_err(bad_input)?;
    progress.finish();
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("creating {}", a.out.display()))
        .map_err(runtime)?;
    let figs = gustrig_report::build(&session);
    let mut written = Vec::new();
    for (i, f) in figs.iter().enumerate() {
        if progress.shown {
            eprintln!("rendering {} ({}/{})", f.figure.stem, i + 1, figs.len());
        }
        f.figure.render(&a.out).map_err(runtime)?;
        write(&a.out.join(format!("{}.csv", f.figure.stem)), &f.csv)?;
        written.push(f);
    }
    write(
        &a.out.join("index.html"),
        &gustrig_report::index(&a.session, &session, &written),
    )?;
    println!(
        "report: {} figures for {} points in {}",
        written.len(),
        session.points.len(),
        a.out.join("index.html").display()
    );
    Ok(())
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
