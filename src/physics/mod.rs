//! Physical terms, one file each. The energy equation is the seed's; fluid dynamics adds
//! its terms (pressure, viscosity, walls) beside it.

pub mod energy;
pub mod fluid;
