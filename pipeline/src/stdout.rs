//! Standard output of the commands. `print!` panics when the reader of a pipe has gone
//! (`peristalsis inspect x.csv | head`); these end the program quietly with status 0
//! instead, as Unix tools do. Other write errors are reported on standard error.

use std::io::{ErrorKind, Write};

/// Writes `args` to standard output and flushes it (what [`out!`] and [`outln!`] expand to).
pub fn write_stdout(args: std::fmt::Arguments<'_>) {
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_fmt(args).and_then(|()| out.flush()) {
        if e.kind() == ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
        tracing::error!("cannot write to standard output: {e}");
    }
}

/// `print!` that ends quietly on a closed pipe (see [`write_stdout`]).
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::stdout::write_stdout(format_args!($($arg)*))
    };
}

/// `println!` that ends quietly on a closed pipe (see [`write_stdout`]).
macro_rules! outln {
    () => {
        $crate::stdout::write_stdout(format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::stdout::write_stdout(format_args!("{}\n", format_args!($($arg)*)))
    };
}
