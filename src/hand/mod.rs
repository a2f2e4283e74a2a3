//! The two Shadow hands.
