//! A coupled model whose equation is not affine in its states gives its lowering error.
vbi_macros::model!("tests/ui/models/not_linear.vbi");

fn main() {}
