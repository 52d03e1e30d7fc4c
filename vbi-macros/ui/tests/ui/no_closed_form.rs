//! An integrand the engine cannot integrate in closed form gives its lowering error.
vbi_macros::model!("tests/ui/models/no_closed_form.vbi");

fn main() {}
