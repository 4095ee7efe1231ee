//! Printing results on stdout without a panic when the reader has gone.
//!
//! `println!` panics when stdout is a pipe whose reader has exited (`paper_repro eval ... |
//! head -1`). The commands print through [`outln!`](crate::outln) instead: a closed pipe is
//! ignored, so the command finishes and writes all of its outputs, and any other write
//! error is reported on stderr.

use std::fmt::Arguments;
use std::io::{self, Write};

/// Prints one line on stdout (what [`outln!`](crate::outln) expands to).
pub fn print_line(args: Arguments<'_>) {
    if let Err(e) = write_line(&mut io::stdout().lock(), args) {
        eprintln!("warning: could not write to stdout: {e}");
    }
}

/// Writes one line to `out`; a closed pipe is not an error.
fn write_line(out: &mut impl Write, args: Arguments<'_>) -> io::Result<()> {
    match writeln!(out, "{args}").and_then(|()| out.flush()) {
        Err(e) if e.kind() == io::ErrorKind::BrokenPipe => Ok(()),
        other => other,
    }
}

/// `println!` that does not panic on a closed stdout ([`print_line`]).
#[macro_export]
macro_rules! outln {
    ($($arg:tt)*) => {
        $crate::output::print_line(format_args!($($arg)*))
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A writer that fails every write with one kind of error.
    struct Failing(io::ErrorKind);

    impl Write for Failing {
        fn write(&mut self, _: &[u8]) -> io::Result<usize> {
            Err(io::Error::from(self.0))
        }
        fn flush(&mut self) -> io::Result<()> {
            Err(io::Error::from(self.0))
        }
    }

    #[test]
    fn a_closed_pipe_is_not_an_error_and_other_failures_are() {
        let broken = write_line(
            &mut Failing(io::ErrorKind::BrokenPipe),
            format_args!("x {}", 1),
        );
        assert!(broken.is_ok());
        let full = write_line(&mut Failing(io::ErrorKind::StorageFull), format_args!("x"));
        assert_eq!(full.unwrap_err().kind(), io::ErrorKind::StorageFull);
        let mut text = Vec::new();
        write_line(&mut text, format_args!("a {} b", 2)).unwrap();
        assert_eq!(text, b"a 2 b\n");
    }
}
