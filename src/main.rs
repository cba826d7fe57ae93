//! The `raycsg` command. Only `main` chooses exit codes: 0 on success,
//! 1 when the input or a query fails, 2 for a bad command line.

use std::io::Write;
use std::process::ExitCode;

use clap::Parser;
use raycsg::bench::alloc::{Counting, mark_installed};
use raycsg::cli::{Cli, run};

/// Counts live bytes for `raycsg bench` (see `raycsg::bench::alloc`).
#[global_allocator]
static ALLOCATOR: Counting = Counting;

fn main() -> ExitCode {
    mark_installed();
    let cli = Cli::parse();
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let result = run(cli, &mut out);
    let flushed = out.flush();
    match (result, flushed) {
        (Ok(()), Ok(())) => ExitCode::SUCCESS,
        (Err(e), _) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
        (Ok(()), Err(e)) if e.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
        (Ok(()), Err(e)) => {
            eprintln!("error: cannot write <stdout>: {e}");
            ExitCode::from(1)
        }
    }
}
