//! A parameter with a negative COV is reported.
vbi_macros::model!("tests/ui/models/negative_spread.vbi");

fn main() {}
