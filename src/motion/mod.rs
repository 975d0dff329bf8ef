//! Motion: everything that decides where things are at every instant in the simulator.
//!
//! - Ground motion and shake-table motion: strong-motion record readers ([`records`]), the
//!   processing from records to the platen's acceleration, velocity and displacement
//!   ([`input`]).
//! - The building's response to the table motion ([`building`]), the UAV camera's hover drift
//!   ([`drift`]) and the roof accelerometers ([`accelerometer`]).
//!
//! Accelerations are m/s² inside; g appears only at file boundaries ([`records::G`]).

pub mod accelerometer;
pub mod building;
pub mod drift;
pub mod input;
pub mod records;
pub mod synthetic;
pub mod truth;
