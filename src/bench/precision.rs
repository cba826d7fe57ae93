//! f32 against f64 for primary visibility.
