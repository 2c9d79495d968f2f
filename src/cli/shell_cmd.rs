//! `gustrig completions SHELL` and `gustrig man --out DIR`: what an installed command-line
//! tool ships, generated from the same clap definitions the binary parses with, so they
//! cannot drift from it.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, CommandFactory};

use crate::exit::{CmdResult, bad_input, runtime};

#[derive(Debug, Args)]
pub struct CompletionsArgs {
    /// bash, zsh, fish, elvish or powershell; e.g. `gustrig completions bash >
    /// ~/.local/share/bash-completion/completions/gustrig`.
    pub shell: clap_complete::Shell,
}

#[derive(Debug, Args)]
pub struct ManArgs {
    /// Directory for gustrig.1 and one gustrig-SUBCOMMAND.1 per subcommand (created if
    /// missing); view with `man -l DIR/gustrig.1`.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

pub fn completions(a: CompletionsArgs) -> CmdResult {
    let mut cmd = crate::Cli::command();
    clap_complete::generate(a.shell, &mut cmd, "gustrig", &mut std::io::stdout());
    Ok(())
}

pub fn man(a: ManArgs) -> CmdResult {
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("--out {}: cannot create the directory", a.out.display()))
        .map_err(bad_input)?;
    let cmd = crate::Cli::command();
    let mut pages = vec![("gustrig".to_string(), cmd.clone())];
    for sub in cmd.get_subcommands() {
        let name = format!("gustrig-{}", sub.get_name());
        pages.push((name.clone(), sub.clone().name(name)));
    }
    for (name, c) in &pages {
        let mut buf = Vec::new();
        clap_mangen::Man::new(c.clone())
            .render(&mut buf)
            .context("rendering a man page")
            .map_err(runtime)?;
        let path = a.out.join(format!("{name}.1"));
        std::fs::write(&path, buf)
            .with_context(|| format!("writing {}", path.display()))
            .map_err(runtime)?;
    }
    println!("man: {} pages in {}", pages.len(), a.out.display());
    Ok(())
}
