//! Ctrl-C (SIGINT) and SIGTERM: the run's finished trials are already on disk (its
//! journal), so the process says how to go on and exits with 130, as a shell expects of
//! an interrupted command. The run directory's lock stays behind; the resume finds its
//! process gone and takes it over.

use std::sync::Mutex;

/// The command that goes on with the work, once the work has a directory to resume.
static RESUME_COMMAND: Mutex<Option<String>> = Mutex::new(None);

/// Installs the handler; a failure to install it only loses the message.
pub fn install() {
    let installed = ctrlc::set_handler(|| {
        let resume = RESUME_COMMAND.lock().ok().and_then(|c| c.clone());
        match resume {
            Some(command) => eprintln!(
                "\nharness: interrupted; every finished trial is kept. Go on with: {command}"
            ),
            None => eprintln!("\nharness: interrupted before any trial ran"),
        }
        std::process::exit(130);
    });
    if let Err(e) = installed {
        eprintln!("harness: warning: no interrupt handler ({e}); Ctrl-C ends the run silently");
    }
}

/// From now on an interruption names `command` (the first one set wins: a sweep's
/// command, not the command of the point it is running).
pub fn resume_with(command: String) {
    if let Ok(mut slot) = RESUME_COMMAND.lock()
        && slot.is_none()
    {
        *slot = Some(command);
    }
}
