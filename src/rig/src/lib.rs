//! gustrig-rig
