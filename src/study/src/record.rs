//! `cases.json`: every case result of a run or a shard together with the spec that made them,
//! and the merge of shards back into one complete study.
//!
//! Outputs (CSV, plots, summary) are rendered from this file alone, so a merged campaign and
//! an unsharded run render the same bytes. serde_json is built with `float_roundtrip`, so the
//! numbers read back are the numbers written.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::cases::CaseResult;
use super::spec::{FORMAT_VERSION, Spec};
use crate::StudyError;
use crate::error::invalid;

pub const CASES_FILE: &str = "cases.json";
const FORMAT: &str = "gustrig-study-cases";

/// Shard I of N takes the cases whose index is I modulo N.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub fn owns(&self, case_index: usize) -> bool {
        case_index % self.count == self.index
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// `I/N` with N >= 1 and 0 <= I < N (clap reports the error with the flag's name).
pub fn parse_shard(s: &str) -> Result<Shard, String> {
    if s.trim() == "auto" {
        return shard_from_env(|k| std::env::var(k).ok());
    }
    let (i, n) = s
        .split_once('/')
        .ok_or_else(|| "expected I/N, e.g. 0/4 (shard I of N, counted from 0)".to_string())?;
    let num = |v: &str, what: &str| {
        v.trim()
            .parse::<usize>()
            .map_err(|_| format!("{what} `{v}` is not a whole number (expected I/N, e.g. 0/4)"))
    };
    let (index, count) = (num(i, "shard index")?, num(n, "shard count")?);
    if count == 0 {
        return Err("the shard count N must be at least 1".into());
    }
    if index >= count {
        return Err(format!(
            "shard index {index} must be below the shard count {count} (shards are 0..{})",
            count - 1
        ));
    }
    Ok(Shard { index, count })
}

/// `--shard auto`: the shard a scheduler's array task is. Slurm job arrays give
/// `SLURM_ARRAY_TASK_ID` with `SLURM_ARRAY_TASK_COUNT` (or `SLURM_ARRAY_TASK_MIN`/`_MAX`, for
/// arrays not numbered from 0); a Kubernetes Indexed Job gives `JOB_COMPLETION_INDEX`, with
/// the job's completions count in `JOB_COMPLETIONS` (Kubernetes does not set it: the job's
/// manifest must).
pub fn shard_from_env(get: impl Fn(&str) -> Option<String>) -> Result<Shard, String> {
    let num = |k: &str| -> Result<Option<usize>, String> {
        get(k)
            .map(|v| {
                v.trim()
                    .parse::<usize>()
                    .map_err(|_| format!("--shard auto: {k}={v:?} is not a whole number"))
            })
            .transpose()
    };
    let checked = |index: usize, count: usize, from: &str| {
        if count == 0 || index >= count {
            Err(format!(
                "--shard auto: {from} gives shard {index} of {count}: expected an index below the count"
            ))
        } else {
            Ok(Shard { index, count })
        }
    };
    if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
        if let Some(count) = num("SLURM_ARRAY_TASK_COUNT")? {
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            return checked(id.saturating_sub(min), count, "SLURM_ARRAY_TASK_ID/COUNT");
        }
        if let (Some(min), Some(max)) = (num("SLURM_ARRAY_TASK_MIN")?, num("SLURM_ARRAY_TASK_MAX")?)
            && max >= min
            && id >= min
        {
            return checked(id - min, max - min + 1, "SLURM_ARRAY_TASK_ID/MIN/MAX");
        }
        return Err(
            "--shard auto: SLURM_ARRAY_TASK_ID is set but neither SLURM_ARRAY_TASK_COUNT nor \
             SLURM_ARRAY_TASK_MIN/MAX: is this a job array (sbatch --array)?"
                .into(),
        );
    }
    if let Some(index) = num("JOB_COMPLETION_INDEX")? {
        let Some(count) = num("JOB_COMPLETIONS")? else {
            return Err(
                "--shard auto: JOB_COMPLETION_INDEX is set but JOB_COMPLETIONS is not: set it \
                 in the Indexed Job's manifest to its completions count"
                    .into(),
            );
        };
        return checked(index, count, "JOB_COMPLETION_INDEX/JOB_COMPLETIONS");
    }
    Err(
        "--shard auto: no scheduler shard in the environment (expected SLURM_ARRAY_TASK_ID \
         with SLURM_ARRAY_TASK_COUNT, or JOB_COMPLETION_INDEX with JOB_COMPLETIONS)"
            .into(),
    )
}

#[cfg(test)]
mod shard_env_tests {
    use super::*;

    fn env<'a>(pairs: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |k| {
            pairs
                .iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| (*v).to_string())
        }
    }

    #[test]
    fn slurm_and_kubernetes_shards_come_from_their_variables() {
        let s = |p: &[(&str, &str)]| shard_from_env(env(p));
        assert_eq!(
            s(&[
                ("SLURM_ARRAY_TASK_ID", "2"),
                ("SLURM_ARRAY_TASK_COUNT", "4")
            ]),
            Ok(Shard { index: 2, count: 4 })
        );
        assert_eq!(
            s(&[
                ("SLURM_ARRAY_TASK_ID", "7"),
                ("SLURM_ARRAY_TASK_MIN", "5"),
                ("SLURM_ARRAY_TASK_MAX", "8")
            ]),
            Ok(Shard { index: 2, count: 4 })
        );
        assert_eq!(
            s(&[("JOB_COMPLETION_INDEX", "0"), ("JOB_COMPLETIONS", "3")]),
            Ok(Shard { index: 0, count: 3 })
        );
        for bad in [
            &[][..],
            &[("SLURM_ARRAY_TASK_ID", "1")][..],
            &[
                ("SLURM_ARRAY_TASK_ID", "x"),
                ("SLURM_ARRAY_TASK_COUNT", "4"),
            ][..],
            &[
                ("SLURM_ARRAY_TASK_ID", "4"),
                ("SLURM_ARRAY_TASK_COUNT", "4"),
            ][..],
            &[("JOB_COMPLETION_INDEX", "1")][..],
        ] {
            let e = s(bad).expect_err("refused");
            assert!(e.starts_with("--shard auto: "), "{e}");
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseRecord {
    pub index: usize,
    pub label: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub result: Option<CaseResult>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CasesFile {
    pub format: String,
    pub study_id: String,
    pub spec: Spec,
    pub total_cases: usize,
    /// `None` for a complete study (an unsharded run or a merge).
    pub shard: Option<Shard>,
    /// Sorted by index.
    pub cases: Vec<CaseRecord>,
}

impl CasesFile {
    pub fn new(spec: Spec, shard: Option<Shard>, cases: Vec<CaseRecord>) -> Self {
        Self {
            format: FORMAT.into(),
            study_id: spec.study_id(),
            total_cases: spec.cases().len(),
            spec,
            shard,
            cases,
        }
    }

    pub fn failed(&self) -> Vec<&CaseRecord> {
        self.cases.iter().filter(|c| c.error.is_some()).collect()
    }
}

pub fn write(dir: &Path, f: &CasesFile) -> Result<(), StudyError> {
    let path = dir.join(CASES_FILE);
    let text = serde_json::to_string(f).map_err(|source| StudyError::Json {
        what: "serialising the case results".into(),
        source,
    })?;
    std::fs::write(&path, text).map_err(StudyError::writing(&path))
}

/// Reads and checks one run's or shard's `cases.json` (errors name the directory).
pub fn read(dir: &Path) -> Result<CasesFile, StudyError> {
    let path = dir.join(CASES_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        StudyError::Invalid(format!(
            "{}: no {CASES_FILE} (expected the --out directory of a `gustrig study` run): {e}",
            dir.display()
        ))
    })?;
    let f: CasesFile = serde_json::from_str(&text).map_err(|source| StudyError::Json {
        what: format!("{}: not a study case file", path.display()),
        source,
    })?;
    if f.format != FORMAT || f.spec.format_version != FORMAT_VERSION {
        invalid!(
            "{}: format {} version {}, this gustrig reads {FORMAT} version {FORMAT_VERSION}",
            path.display(),
            f.format,
            f.spec.format_version
        );
    }
    if f.study_id != f.spec.study_id() {
        invalid!(
            "{}: study_id {} does not match its own parameters (edited or damaged file)",
            path.display(),
            f.study_id
        );
    }
    let total = f.spec.cases().len();
    if f.total_cases != total {
        invalid!(
            "{}: total_cases {} but its parameters give {total} cases",
            path.display(),
            f.total_cases
        );
    }
    if let Some(c) = f.cases.iter().find(|c| c.index >= total) {
        invalid!(
            "{}: case index {} is outside the study's {total} cases",
            path.display(),
            c.index
        );
    }
    Ok(f)
}

/// Joins shards of one study: same identity, every case exactly once.
pub fn merge(inputs: Vec<(PathBuf, CasesFile)>) -> Result<CasesFile, StudyError> {
    let Some((first_dir, first)) = inputs.first() else {
        invalid!("study merge: no input directories");
    };
    for (dir, f) in &inputs[1..] {
        if f.study_id != first.study_id {
            invalid!(
                "{}: a shard of another study (study_id {}, {}) than {} (study_id {}, {}): \
                 shards must come from the same command, parameters and rig",
                dir.display(),
                f.study_id,
                f.spec.study.kind(),
                first_dir.display(),
                first.study_id,
                first.spec.study.kind()
            );
        }
    }
    let mut owner: BTreeMap<usize, (&Path, CaseRecord)> = BTreeMap::new();
    for (dir, f) in &inputs {
        for c in &f.cases {
            if let Some((other, _)) = owner.get(&c.index) {
                invalid!(
                    "case {} ({}) is in both {} and {}: give each shard once",
                    c.index,
                    c.label,
                    other.display(),
                    dir.display()
                );
            }
            owner.insert(c.index, (dir.as_path(), c.clone()));
        }
    }
    let missing: Vec<usize> = (0..first.total_cases)
        .filter(|i| !owner.contains_key(i))
        .collect();
    if !missing.is_empty() {
        let shown: Vec<String> = missing.iter().take(12).map(|i| i.to_string()).collect();
        let given: Vec<String> = inputs
            .iter()
            .map(|(_, f)| f.shard.map_or("complete".to_string(), |s| s.to_string()))
            .collect();
        // The shards to run again, in the form a job array takes (`--array=3,7`).
        let again = inputs.iter().find_map(|(_, f)| f.shard).map(|s| {
            let idx: std::collections::BTreeSet<usize> =
                missing.iter().map(|i| i % s.count).collect();
            let list: Vec<String> = idx.iter().map(|i| i.to_string()).collect();
            format!(
                "; missing shards of {}: {} (resubmit them: sbatch --array={} array.sbatch)",
                s.count,
                list.join(", "),
                list.join(",")
            )
        });
        invalid!(
            "{} of {} cases missing (case {}{}); shards given: {}{}",
            missing.len(),
            first.total_cases,
            shown.join(", "),
            if missing.len() > shown.len() {
                ", ..."
            } else {
                ""
            },
            given.join(", "),
            again.unwrap_or_default()
        );
    }
    let cases = owner.into_values().map(|(_, c)| c).collect();
    Ok(CasesFile::new(first.spec.clone(), None, cases))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_syntax_and_ownership() {
        let s = parse_shard("1/3").expect("valid");
        assert!(s.owns(4) && !s.owns(3));
        assert!(parse_shard("3/3").expect_err("I = N").contains("below"));
        assert!(
            parse_shard("0/0")
                .expect_err("N = 0")
                .contains("at least 1")
        );
        assert!(
            parse_shard("a/2")
                .expect_err("letters")
                .contains("whole number")
        );
        assert!(parse_shard("2").expect_err("no slash").contains("I/N"));
    }
}
