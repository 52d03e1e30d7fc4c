//! Three mistakes in one file give three `compile_error!`s, in file order.
vbi_macros::model!("tests/ui/models/three_mistakes.vbi");

fn main() {}
