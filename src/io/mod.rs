//! Reading and writing files. Everything here may fail with an error that names the file, the line and
//! the value; nothing in `physics` or `engine` touches a file.

pub mod atomic;
pub mod checkpoint;
pub mod csv;
pub mod lammps;
pub mod state;
