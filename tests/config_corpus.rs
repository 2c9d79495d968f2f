//! End-to-end: `gustrig config check` accepts the shipped rigs and rejects every file of the
//! invalid corpus with exit 2 and its expected message.

use std::path::Path;
use std::process::Command;

fn check(path: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_gustrig"))
        .args(["config", "check"])
        .arg(path)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run gustrig")
}

#[test]
fn shipped_rigs_are_valid() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("rig-config");
    let mut n = 0;
    for e in std::fs::read_dir(&root).expect("rig-config") {
        let p = e.expect("entry").path();
        if p.extension().is_some_and(|x| x == "toml") {
            let out = check(&p);
            assert!(
                out.status.success(),
                "{}: {}",
                p.display(),
                String::from_utf8_lossy(&out.stderr)
            );
            assert!(String::from_utf8_lossy(&out.stdout).contains("valid"));
            n += 1;
        }
    }
    assert!(n >= 1);
}

#[test]
fn invalid_corpus_is_rejected_with_its_message() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("rig-config/invalid");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).expect("invalid dir") {
        let p = e.expect("entry").path();
        if p.extension().is_none_or(|x| x != "toml") {
            continue;
        }
        let expected_path = p.with_extension("expected");
        let expected = std::fs::read_to_string(&expected_path)
            .unwrap_or_else(|_| panic!("{} has no .expected file", p.display()));
        let out = check(&p);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{}: {err}", p.display());
        for line in expected.lines().filter(|l| !l.trim().is_empty()) {
            assert!(
                err.contains(line.trim()),
                "{}: `{}` not in: {err}",
                p.display(),
                line.trim()
            );
        }
        assert!(!err.contains("panicked"));
        n += 1;
    }
    assert!(n >= 12, "corpus has only {n} files");
}
