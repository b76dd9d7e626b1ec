use clap::Parser;

fn main() {
    quiet_wayland_probe();
    let cli = facl::cli::Cli::parse();
    if let Err(error) = facl::cli::dispatch(cli) {
        eprintln!("error: {error}");
        std::process::exit(error.exit_code());
    }
}

/// Without a desktop session (neither `XDG_RUNTIME_DIR` nor `WAYLAND_DISPLAY` set), the Vulkan
/// driver's probe of Wayland presentation makes libwayland print "error: XDG_RUNTIME_DIR is
/// invalid or not set in the environment." twice per adapter enumeration, though the engine
/// presents nothing. An absolute `WAYLAND_DISPLAY` that names no socket makes that probe fail
/// quietly.
fn quiet_wayland_probe() {
    let unset = |name| std::env::var_os(name).is_none();
    if unset("XDG_RUNTIME_DIR") && unset("WAYLAND_DISPLAY") {
        // SAFETY: the first thing `main` does, before any other thread exists.
        unsafe { std::env::set_var("WAYLAND_DISPLAY", "/nonexistent/facl-no-wayland-session") };
    }
}
