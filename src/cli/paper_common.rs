//! What `vbi paper`'s sections 5.1 ([`super::paper`]) and 5.2 ([`super::paper_rough`]) share:
//! the time grid and markdown rows.

use vbi_core::analysis::{default_t_end, merge_times, Grid, Scenario, DEFAULT_DT, TABLE_TIMES};

use super::CliError;

/// The evaluation times of a case and the indices of the table times: with `figures` the grid
/// `0, 0.01, ..., max(L/v, 4.4)` with the table times merged in, else the table times alone.
pub fn time_grid(sc: &Scenario, figures: bool) -> Result<(Vec<f64>, Vec<usize>), CliError> {
    if !figures {
        return Ok((TABLE_TIMES.to_vec(), (0..TABLE_TIMES.len()).collect()));
    }
    let t_end = default_t_end(sc)?.max(TABLE_TIMES[3]);
    Ok(merge_times(
        Grid::uniform_times(t_end, DEFAULT_DT)?,
        &TABLE_TIMES,
    ))
}

/// One markdown table row.
pub fn md_row(cells: &[String]) -> String {
    format!("| {} |\n", cells.join(" | "))
}
