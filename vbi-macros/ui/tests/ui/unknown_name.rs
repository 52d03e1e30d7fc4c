//! A misspelt name is reported with a suggestion.
vbi_macros::model!("tests/ui/models/unknown_name.vbi");

fn main() {}
