//! Motion: everything that decides where things are at every instant in the simulator: the
//! building's response to the table motion ([`building`]), the UAV camera's hover drift
//! ([`drift`]) and the roof accelerometers ([`accelerometer`]).

pub mod accelerometer;
pub mod building;
pub mod drift;
