//! Cross-crate test helpers: the dense nalgebra reference implementation.
