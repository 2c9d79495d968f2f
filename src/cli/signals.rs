//! Signal handling for the long-running subcommands. tokio watches the signals on its own
//! thread (the real-time loop never touches tokio); the loop polls the flag and turns it into
//! an operator abort, which stops the excitation and finishes the log: Ctrl-C, SIGTERM and
//! SIGHUP (a closed terminal, a scheduler's cancel) are never a kill.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

pub fn watch_stop_signals(stop: Arc<AtomicBool>) {
    std::thread::spawn(move || {
        let Ok(rt) = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
        else {
            return;
        };
        rt.block_on(async {
            use tokio::signal::unix::{SignalKind, signal};
            let (Ok(mut term), Ok(mut hup)) = (
                signal(SignalKind::terminate()),
                signal(SignalKind::hangup()),
            ) else {
                let _ = tokio::signal::ctrl_c().await;
                return;
            };
            tokio::select! {
                _ = tokio::signal::ctrl_c() => {}
                _ = term.recv() => {}
                _ = hup.recv() => {}
            }
        });
        stop.store(true, Ordering::SeqCst);
    });
}

/// Enter on the terminal answers what the run waits for: it resumes an operator prompt
/// ("set the bi-beam to 9.7 cm") and re-arms after a trip (the runner maps it by state). A
/// closed or redirected stdin ends the watcher without sending anything.
pub fn enter_resumes(operator: Arc<std::sync::atomic::AtomicU8>) {
    use std::io::IsTerminal;
    if !std::io::stdin().is_terminal() {
        return;
    }
    let Some(resume) =
        gustrig_session::live::command_code(gustrig_control::OperatorCommand::Resume)
    else {
        return;
    };
    std::thread::spawn(move || {
        let mut line = String::new();
        while matches!(std::io::stdin().read_line(&mut line), Ok(n) if n > 0) {
            operator.store(resume, Ordering::SeqCst);
            line.clear();
        }
    });
}
