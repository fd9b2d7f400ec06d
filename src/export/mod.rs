//! An impact and its agglomerate in the files of the tools DEM users already have: a ParaView time
//! series ([`vtk`]), a LAMMPS dump for OVITO and a LAMMPS/LIGGGHTS data file ([`lammps`]). `agglo
//! export` writes them from the store: the frames from the impact's MCAP recording (its raw frames,
//! full precision of the recording: `f32`), the agglomerate from the state of the stage that made it.
//! The writers are pure functions of the frames and particles.

pub mod lammps;
pub mod vtk;

/// What `agglo export` writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// A ParaView time series: `impact.pvd` and its `.vtp` files (particles, bridges, contacts,
    /// the plane).
    Vtk,
    /// A LAMMPS dump of every frame (`impact.dump`: id type x y z radius vx vy vz), for OVITO.
    LammpsDump,
    /// The agglomerate as a LAMMPS data file (`agglomerate.data`, atom_style sphere; LIGGGHTS
    /// granular), before its impact.
    LammpsData,
}
