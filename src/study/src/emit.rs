//! `gustrig study KIND ... --emit slurm|k8s --shards N --out DIR`: the campaign as a
//! scheduler job instead of a run. The scripts hold this very command line with the shard
//! and its output directory put in: a Slurm job array with a merge job `afterok` on it (and
//! `submit.sh` to submit both), or a Kubernetes Indexed Job with its merge Job. Each array
//! task passes its shard as `INDEX/N` rather than `--shard auto`, so that resubmitting only
//! the missing indices (`--array=3,7`, as `study merge` prints them) keeps the shard count.

use std::ffi::OsString;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::StudyError;
use crate::error::invalid;

/// Where each shard of a study writes: named by the study's identity and the shard's index,
/// so a retry finds its own complete output (and skips) and two studies never mix.
pub fn shard_dir(out: &Path, study_id: &str, index: &str) -> PathBuf {
    out.join("shards").join(format!("{study_id}-{index}"))
}

/// The scheduler scripts a campaign is emitted as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Emit {
    Slurm,
    K8s,
}

/// This process's command line without `--emit`, `--shards`, `--shard`, `--out` and
/// `--threads` (and their values), to which each task adds its own.
fn base_args(args: &[OsString]) -> Result<Vec<String>, StudyError> {
    let mut out = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let a = a
            .to_str()
            .ok_or_else(|| StudyError::Invalid(format!("--emit: argument {a:?} is not UTF-8")))?;
        let flag = a.split_once('=').map_or(a, |(f, _)| f);
        if ["--emit", "--shards", "--shard", "--out", "--threads"].contains(&flag) {
            if !a.contains('=') {
                it.next();
            }
            continue;
        }
        out.push(a.to_string());
    }
    Ok(out)
}

/// Single-quoted for sh, so any path or value survives as one word.
fn sh_quote(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c))
    {
        return s.to_string();
    }
    format!("'{}'", s.replace('\'', r"'\''"))
}

fn sh_line(words: &[String]) -> String {
    words
        .iter()
        .map(|w| sh_quote(w))
        .collect::<Vec<_>>()
        .join(" ")
}

/// What the scripts are made from.
#[derive(Debug)]
pub struct Campaign<'a> {
    pub exe: PathBuf,
    pub workdir: PathBuf,
    /// argv without the program name.
    pub args: &'a [OsString],
    pub kind: &'a str,
    pub study_id: &'a str,
    pub shards: usize,
    /// The campaign's directory (absolute).
    pub out: PathBuf,
    pub threads: Option<usize>,
}

/// Writes the scripts under `out/slurm` or `out/k8s`; returns the line to submit them with.
pub fn write(c: &Campaign<'_>, emit: Emit) -> Result<String, StudyError> {
    if !(1..=10_000).contains(&c.shards) {
        invalid!("--shards {}: expected 1 to 10000 array tasks", c.shards);
    }
    let mut study = vec![c.exe.display().to_string()];
    study.extend(base_args(c.args)?);
    let merged = c.out.join("merged");
    let dir = c.out.join(match emit {
        Emit::Slurm => "slurm",
        Emit::K8s => "k8s",
    });
    std::fs::create_dir_all(&dir).map_err(|source| StudyError::Io {
        what: "--out: cannot create",
        path: dir.clone(),
        source,
    })?;
    let shard_dirs: Vec<String> = (0..c.shards)
        .map(|i| {
            shard_dir(&c.out, c.study_id, &i.to_string())
                .display()
                .to_string()
        })
        .collect();
    let mut merge = vec![c.exe.display().to_string(), "study".into(), "merge".into()];
    merge.extend(shard_dirs.iter().cloned());
    merge.extend(["--out".into(), merged.display().to_string()]);
    let files = match emit {
        Emit::Slurm => slurm(c, &study, &merge, &dir),
        Emit::K8s => k8s(c, &study, &merge),
    };
    for (name, text) in &files {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(StudyError::writing(&path))?;
    }
    Ok(match emit {
        Emit::Slurm => format!(
            "bash {}",
            sh_quote(&dir.join("submit.sh").display().to_string())
        ),
        Emit::K8s => format!(
            "kubectl apply -f {} and, once it completes, kubectl apply -f {}",
            sh_quote(&dir.join("shards-job.yaml").display().to_string()),
            sh_quote(&dir.join("merge-job.yaml").display().to_string())
        ),
    })
}

fn slurm(
    c: &Campaign<'_>,
    study: &[String],
    merge: &[String],
    dir: &Path,
) -> Vec<(&'static str, String)> {
    let cpus = c.threads.unwrap_or(1).max(1);
    let name = format!("gustrig-{}", c.kind);
    let workdir = sh_quote(&c.workdir.display().to_string());
    let log = |what: &str| sh_quote(&dir.join(what).display().to_string());
    let shard_out = shard_dir(&c.out, c.study_id, "${SLURM_ARRAY_TASK_ID}")
        .display()
        .to_string();
    let mut array = String::new();
    let _ = writeln!(array, "#!/bin/bash");
    let _ = writeln!(array, "#SBATCH --job-name={name}");
    let _ = writeln!(array, "#SBATCH --array=0-{}", c.shards - 1);
    let _ = writeln!(array, "#SBATCH --cpus-per-task={cpus}");
    let _ = writeln!(array, "#SBATCH --chdir={workdir}");
    let _ = writeln!(array, "#SBATCH --output={}", log("shard-%a.log"));
    let _ = writeln!(
        array,
        "# Study {} ({}), shard ${{SLURM_ARRAY_TASK_ID}} of {}: a retried shard whose complete\n\
         # output exists is skipped, so resubmitting the whole array or `--array=3,7` is safe.",
        c.study_id, c.kind, c.shards
    );
    let _ = writeln!(array, "set -euo pipefail");
    let _ = writeln!(
        array,
        "exec {} --threads {cpus} --shard \"${{SLURM_ARRAY_TASK_ID}}/{}\" --out \"{shard_out}\"",
        sh_line(study),
        c.shards
    );
    let mut merge_job = String::new();
    let _ = writeln!(merge_job, "#!/bin/bash");
    let _ = writeln!(merge_job, "#SBATCH --job-name={name}-merge");
    let _ = writeln!(merge_job, "#SBATCH --chdir={workdir}");
    let _ = writeln!(merge_job, "#SBATCH --output={}", log("merge.log"));
    let _ = writeln!(merge_job, "set -euo pipefail");
    let _ = writeln!(merge_job, "exec {}", sh_line(merge));
    let submit = format!(
        "#!/bin/bash\n# The array, then the merge once every task has succeeded.\nset -euo pipefail\n\
         cd \"$(dirname \"$0\")\"\narray=$(sbatch --parsable array.sbatch)\narray=${{array%%;*}}\n\
         merge=$(sbatch --parsable --dependency=afterok:\"$array\" merge.sbatch)\n\
         echo \"array job $array ({} shards), merge job ${{merge%%;*}} -> {}\"\n",
        c.shards,
        c.out.join("merged").display()
    );
    vec![
        ("array.sbatch", array),
        ("merge.sbatch", merge_job),
        ("submit.sh", submit),
    ]
}

fn yaml_list(words: &[String]) -> String {
    words
        .iter()
        .map(|w| format!("\"{}\"", w.replace('\\', "\\\\").replace('"', "\\\"")))
        .collect::<Vec<_>>()
        .join(", ")
}

fn k8s(c: &Campaign<'_>, study: &[String], merge: &[String]) -> Vec<(&'static str, String)> {
    let name = format!(
        "gustrig-{}-{}",
        c.kind,
        &c.study_id[..c.study_id.len().min(8)]
    );
    let cpus = c.threads.unwrap_or(1).max(1);
    // The shard's index comes from the pod (JOB_COMPLETION_INDEX); a shell puts it in the
    // command line. Image and volume are the site's: the campaign directory must be on a
    // volume every pod mounts at the same path.
    let script = format!(
        "exec {} --threads {cpus} --shard \"$JOB_COMPLETION_INDEX/{}\" --out \"{}\"",
        sh_line(study),
        c.shards,
        shard_dir(&c.out, c.study_id, "$JOB_COMPLETION_INDEX").display()
    );
    let pod = |cmd: &str| {
        format!(
            "      restartPolicy: Never\n      containers:\n        - name: gustrig\n          image: gustrig:latest  # the site's image with this gustrig build\n          workingDir: \"{}\"\n          command: {}\n          resources:\n            requests:\n              cpu: \"{cpus}\"\n          volumeMounts:\n            - name: campaign\n              mountPath: \"{}\"\n      volumes:\n        - name: campaign\n          persistentVolumeClaim:\n            claimName: gustrig-campaign  # the site's claim holding the campaign directory\n",
            c.workdir.display(),
            cmd,
            c.out.display()
        )
    };
    let shards = format!(
        "# Study {} ({}): {} shards as an Indexed Job; apply merge-job.yaml once it completes\n\
         # (kubectl wait --for=condition=complete job/{name}).\napiVersion: batch/v1\nkind: Job\n\
         metadata:\n  name: {name}\nspec:\n  completionMode: Indexed\n  completions: {}\n  parallelism: {}\n\
         \x20 backoffLimitPerIndex: 2\n  template:\n    spec:\n{}",
        c.study_id,
        c.kind,
        c.shards,
        c.shards,
        c.shards,
        pod(&yaml_list(&["/bin/sh".into(), "-c".into(), script]))
    );
    let merge_job = format!(
        "apiVersion: batch/v1\nkind: Job\nmetadata:\n  name: {name}-merge\nspec:\n  template:\n    spec:\n{}",
        pod(&yaml_list(merge))
    );
    vec![("shards-job.yaml", shards), ("merge-job.yaml", merge_job)]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn os(v: &[&str]) -> Vec<OsString> {
        v.iter().map(OsString::from).collect()
    }

    #[test]
    fn the_base_command_drops_what_each_task_sets() {
        let a = os(&[
            "study",
            "flutter-vs-kr",
            "--rig",
            "rig-config/duke-hale.toml",
            "--emit",
            "slurm",
            "--shards=4",
            "--out",
            "camp",
            "--kr-points",
            "8",
        ]);
        assert_eq!(
            base_args(&a).expect("utf8"),
            [
                "study",
                "flutter-vs-kr",
                "--rig",
                "rig-config/duke-hale.toml",
                "--kr-points",
                "8"
            ]
        );
    }

    #[test]
    fn words_are_quoted_for_sh() {
        assert_eq!(
            sh_quote("rig-config/duke-hale.toml"),
            "rig-config/duke-hale.toml"
        );
        assert_eq!(sh_quote("my rig's file"), r"'my rig'\''s file'");
        assert_eq!(sh_quote(""), "''");
    }

    #[test]
    fn the_slurm_scripts_hold_the_command_the_shard_and_the_dependency() {
        let dir = std::env::temp_dir().join(format!("gustrig-emit-{}", std::process::id()));
        let args = os(&[
            "study",
            "frequencies-vs-kr",
            "--rig",
            "r.toml",
            "--out",
            "x",
        ]);
        let c = Campaign {
            exe: PathBuf::from("/opt/gustrig"),
            workdir: PathBuf::from("/lab"),
            args: &args,
            kind: "frequencies-vs-kr",
            study_id: "abcd1234",
            shards: 4,
            out: dir.clone(),
            threads: Some(2),
        };
        let submit = write(&c, Emit::Slurm).expect("written");
        assert!(submit.contains("submit.sh"), "{submit}");
        let array = std::fs::read_to_string(dir.join("slurm/array.sbatch")).expect("array");
        assert!(array.contains("#SBATCH --array=0-3"), "{array}");
        assert!(array.contains("#SBATCH --chdir=/lab"), "{array}");
        assert!(
            array.contains(
                "exec /opt/gustrig study frequencies-vs-kr --rig r.toml --threads 2 --shard \"${SLURM_ARRAY_TASK_ID}/4\""
            ),
            "{array}"
        );
        assert!(
            array.contains("/shards/abcd1234-${SLURM_ARRAY_TASK_ID}\""),
            "{array}"
        );
        let merge = std::fs::read_to_string(dir.join("slurm/merge.sbatch")).expect("merge");
        assert!(merge.contains("study merge"), "{merge}");
        assert!(merge.contains("shards/abcd1234-3 --out"), "{merge}");
        let submit = std::fs::read_to_string(dir.join("slurm/submit.sh")).expect("submit");
        assert!(submit.contains("--dependency=afterok:"), "{submit}");
        write(&c, Emit::K8s).expect("k8s");
        let job = std::fs::read_to_string(dir.join("k8s/shards-job.yaml")).expect("job");
        assert!(job.contains("completionMode: Indexed") && job.contains("completions: 4"));
        assert!(job.contains("$JOB_COMPLETION_INDEX/4"), "{job}");
        let _ = std::fs::remove_dir_all(&dir);
        assert!(
            write(&Campaign { shards: 0, ..c }, Emit::Slurm)
                .expect_err("no shards")
                .to_string()
                .contains("--shards 0")
        );
    }
}
