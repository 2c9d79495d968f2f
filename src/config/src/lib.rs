//! gustrig-config
