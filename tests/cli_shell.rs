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

/// Without `--rig`: `$GUSTRIG_RIG`, else the checkout's rig file under the current
/// directory; outside a checkout with neither, bad input naming the file looked for.
#[test]
fn the_rig_file_is_found_without_rig_outside_the_checkout() {
    let elsewhere = scratch("cli-rig-lookup");
    let rig = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("rig-config/duke-hale.toml");
    let run = |env: Option<&std::path::Path>| {
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_gustrig"));
        c.args(["modes", "--json"])
            .current_dir(&elsewhere)
            .env_remove("GUSTRIG_RIG");
        if let Some(p) = env {
            c.env("GUSTRIG_RIG", p);
        }
        c.output().expect("run gustrig")
    };
    let o = run(Some(&rig));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let modes: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert!(modes.to_string().contains("frequency_hz"), "{modes}");
    let o = run(None);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("rig-config/duke-hale.toml"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // In the checkout the default is found as before.
    let o = gustrig(&["modes", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_dir_all(&elsewhere);
}
