//! Tests of the object module.
