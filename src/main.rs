//! The `valvetol` command: thin; parses arguments and calls the library.

fn main() {
    quiet_vulkan_loader();
    // SIGINT / SIGTERM: a run stops at its next chunk, keeps its work, says how to resume
    // and exits 130 / 143 (valvetol::interrupt); without handlers the defaults stay.
    if let Err(e) = valvetol::interrupt::install() {
        eprintln!("warning: cannot handle SIGINT/SIGTERM ({e}): an interrupted run stops at once");
    }
    std::process::exit(valvetol::cli::main());
}

/// Probing for GPU adapters loads the Vulkan driver, which prints "XDG_RUNTIME_DIR is
/// invalid" when that folder is missing (as in containers and CI). Give it a private
/// folder before any thread starts, so a CPU-only user sees no spurious error.
fn quiet_vulkan_loader() {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let valid =
            std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| std::path::Path::new(&d).is_dir());
        if !valid {
            let dir = std::env::temp_dir().join("valvetol-runtime");
            if std::fs::create_dir_all(&dir).is_ok()
                && std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).is_ok()
            {
                // Single-threaded here: nothing else reads the environment yet.
                std::env::set_var("XDG_RUNTIME_DIR", &dir);
            }
        }
    }
}
