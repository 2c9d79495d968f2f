//! Ctrl-C handling for the long-running subcommands. tokio watches the signal on its own
//! thread (the real-time loop never touches tokio); the loop polls the flag and turns it into
//! an operator abort, which stops the excitation: Ctrl-C is never a kill.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

pub fn watch_ctrl_c(stop: Arc<AtomicBool>) {
    std::thread::spawn(move || {
        let Ok(rt) = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
        else {
            return;
        };
        rt.block_on(async {
            let _ = tokio::signal::ctrl_c().await;
        });
        stop.store(true, Ordering::SeqCst);
    });
}
