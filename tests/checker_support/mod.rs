//! Helpers shared by the integration tests.
#![allow(dead_code)]

pub mod boards;
pub mod mitsuba;
pub mod synthetic;
