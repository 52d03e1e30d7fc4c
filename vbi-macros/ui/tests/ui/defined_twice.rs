//! A parameter declared twice is reported at its second definition.
vbi_macros::model!("tests/ui/models/defined_twice.vbi");

fn main() {}
