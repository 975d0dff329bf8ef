//! Ground motion and shake-table motion: strong-motion record readers, the synthetic stochastic
//! generator, and the processing from records to the platen's acceleration, velocity and displacement.
//!
//! Accelerations are m/s² inside; g appears only at file boundaries ([`records::G`]).

pub mod input;
pub mod records;
pub mod synthetic;
