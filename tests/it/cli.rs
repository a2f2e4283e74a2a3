//! Tests of the cli module.
