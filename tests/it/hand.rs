//! Tests of the hand module.
