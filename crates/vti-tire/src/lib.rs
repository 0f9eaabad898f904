//! # vti-tire — tire–terrain traction and the rigid lugged reference tire
//!
//! [`traction`] turns contact points and the latest patch into the forces they put on the soil
//! (normal pressure from the patch's contact stiffness and damping, Janosi–Hanamoto shear with
//! the Mohr–Coulomb limit and Madsen's interlock blend, Rankine bulldozing). [`rigid`] is the
//! lugged rigid tire that uses it. Depends on vti-client and vti-protocol only, so any tire
//! model can link it.

pub mod rigid;
pub mod traction;

pub use rigid::{Pose, RigidTire, RigidTireSpec, TireForces};
pub use traction::{point_force, ContactSample, PointForce, TractionParams};
