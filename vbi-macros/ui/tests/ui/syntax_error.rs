//! A syntax error is reported at the offending token.
vbi_macros::model!("tests/ui/models/syntax_error.vbi");

fn main() {}
