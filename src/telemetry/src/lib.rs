//! gustrig-telemetry
