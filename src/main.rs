//! The `lavascape` command line. Argument parsing lives in [`cli`]; every command is a thin
//! layer over the library.

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
