//! `player bench`: steady-state per-pass timings over light sweeps, CSV, JSON and charts.

pub mod charts;
pub mod results;
