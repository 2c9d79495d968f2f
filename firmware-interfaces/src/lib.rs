#![no_std]
//! gustrig-frames
