//! The application behind `dtm-retarget`: arguments, subcommands, running a pipeline,
//! failures and warnings. `main.rs` only wires them.

pub(crate) mod args;
pub(crate) mod commands;
pub(crate) mod error;
pub(crate) mod run;
pub(crate) mod warnings;
