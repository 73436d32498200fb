//! cageloop-core: the hot loops of the caging-loop pipeline of Liu et al.,
//! *Caging Loops in Shape Embedding Space* (ICRA 2018).
//!
//! Pure Rust, no Python and no files: every function takes plain slices and
//! returns plain vectors, so the PyO3 layer (`rust/py`) stays a thin wrapper.
//! Units are whatever the caller uses (cageloop passes metres).
//!
//! | module        | paper                    | what                                           |
//! |---------------|--------------------------|------------------------------------------------|
//! | [`rbf`]       | §V-A                     | evaluate the offset RBF f, ∇f and its Hessian  |
//! | [`space`]     | §IV-B Thm 2, §VI         | the voxel grasping space G_r and its neighbours|
//! | [`field`]     | §IV-A (tightening)       | trilinear sampling of f on the grid            |
//! | [`distance`]  | §IV-A                    | fast marching distance field D_p inside G_r    |
//! | [`critical`]  | §IV-A Thm 1              | Morse saddles and maxima of D_p                |
//! | [`trace`]     | §IV-A, Alg. 2            | p-based loops traced from critical points      |
//! | [`tighten`]   | §III-B Def. 2, §IV-B     | shorten a loop against the continuous field    |
//! | [`merge`]     | §IV-B                    | merge copies of one loop from different bases  |
//! | [`mesh`]      | §V-B (interference)      | exact point-to-mesh distance through a BVH     |
//! | [`kdtree`]    | §V-B (interference)      | nearest surface samples of a point             |
//! | [`hand`]      | §V-B (configuration)     | finger kinematics, hand samples, closing search|

pub mod critical;
pub mod distance;
pub mod field;
pub mod geom;
pub mod hand;
pub mod kdtree;
pub mod merge;
pub mod mesh;
pub mod rbf;
pub mod space;
pub mod tighten;
pub mod trace;
