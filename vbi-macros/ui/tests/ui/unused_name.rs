//! A `let` that nothing uses is reported.
vbi_macros::model!("tests/ui/models/unused_name.vbi");

fn main() {}
