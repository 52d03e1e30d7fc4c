//! The `vbi` command: see `docs/cli.md` and [`vbi::cli`].

fn main() -> std::process::ExitCode {
    vbi::cli::main()
}
