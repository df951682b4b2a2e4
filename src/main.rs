//! The needle-twin command line. Everything it does is the library's
//! (`needle_twin::app::cli`): this is only its entry point.

fn main() -> std::process::ExitCode {
    needle_twin::app::cli::main()
}
