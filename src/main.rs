//! The `fissure` binary: see [`fissure::cli`].

fn main() -> std::process::ExitCode {
    let code = fissure::cli::main_with_args(std::env::args_os());
    std::process::ExitCode::from(code.clamp(0, 255) as u8)
}
