//! A model file that does not exist is reported, not a panic.
vbi_macros::model!("tests/ui/models/does_not_exist.vbi");

fn main() {}
