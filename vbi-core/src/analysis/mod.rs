//! Moment methods and Monte Carlo over time histories.
