//! gustrig-model
