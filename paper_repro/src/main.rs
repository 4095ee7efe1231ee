//! `paper_repro`: the one binary of the DAML reproduction.
fn main() {}
