//! # vti-tire — tire–terrain traction and the rigid lugged reference tire
//!
//! [`traction`] turns contact points and the latest patch into the forces they put on the soil
//! (normal pressure from the patch's contact stiffness and damping, Janosi–Hanamoto shear with
//! the Mohr–Coulomb limit and Madsen's interlock blend, Rankine bulldozing). [`rigid`] is the
//! lugged rigid tire that uses it; [`flex`] a flexible tire (a tread ring on a radial spring–damper
//! bed) on the same model. Depends on vti-client and vti-protocol only, so any tire
//! model can link it; [`capi`] is the C API of all of it (`include/vti_tire.h`, `-lvti_tire`).

pub mod capi;
pub mod flex;
pub mod rigid;
#[cfg(test)]
mod test_patch;
pub mod traction;

pub use flex::{FlexTire, FlexTireSpec};
pub use rigid::{Pose, RigidTire, RigidTireSpec, TireForces, TireSpecError};
pub use traction::{bulldozing_force, point_force, ContactSample, PointForce, TractionParams};
