//! Assembles concrete stages from a pipeline description.
