//! What an installed command-line tool ships: completions for the common shells and man pages
//! generated from the parser itself, the version on every subcommand, the exit codes in
//! `--help`, and a clear refusal of an unknown shell.

mod common;
use common::{gustrig, scratch};

#[test]
fn completions_man_pages_version_and_exit_codes() {
    for shell in ["bash", "zsh", "fish"] {
        let o = gustrig(&["completions", shell]);
        assert!(
            o.status.success(),
            "{shell}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let text = String::from_utf8_lossy(&o.stdout);
        // Subcommands and their flags are completed.
        assert!(
            text.contains("clearance") && text.contains("foxglove"),
            "{shell}"
        );
    }
    let o = gustrig(&["completions", "tcsh"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("tcsh"));

    let dir = scratch("man");
    let o = gustrig(&["man", "--out", dir.to_str().expect("utf8")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let top = std::fs::read_to_string(dir.join("gustrig.1")).expect("gustrig.1");
    assert!(top.starts_with(".ie") || top.contains(".TH"), "{top}");
    assert!(top.contains("Exit status"), "exit codes in the page");
    let run = std::fs::read_to_string(dir.join("gustrig-run.1")).expect("gustrig-run.1");
    assert!(run.contains("foxglove") && run.contains("rearm"), "{run}");

    let version = env!("CARGO_PKG_VERSION");
    for args in [
        &["--version"][..],
        &["run", "--version"],
        &["study", "merge", "--version"],
    ] {
        let o = gustrig(args);
        assert!(o.status.success(), "{args:?}");
        assert!(
            String::from_utf8_lossy(&o.stdout).contains(version),
            "{args:?}"
        );
    }
    let help = gustrig(&["--help"]);
    assert!(String::from_utf8_lossy(&help.stdout).contains("3 interlock"));
}
