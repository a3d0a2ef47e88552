//! Model-free evaluation metrics for generated dance (issue 7).
//!
//! Two families live here:
//!
//! - **Classic metrics**, as Bailando (Li Siyao et al., CVPR 2022, following AIST++/FACT)
//!   defines them, computed on forward-kinematics joint positions: FID_k and FID_g
//!   (Fréchet distance of kinetic and geometric motion features), Div_k and Div_g (mean
//!   pairwise feature distance after normalising by the ground truth's statistics), and the
//!   beat-alignment score BAS. Physical plausibility (foot skating, ground penetration)
//!   sits beside them.
//! - **Retrieval-metric maths** of the MATHDance paper (R@k, median/mean rank, MM-Dist,
//!   M-Dist, DIV, FID on embeddings), given embeddings from any encoder. The contrastive
//!   evaluator that produces those embeddings is a neural network and lives elsewhere.
//!
//! Every deliberate difference from the reference Python code is documented at the place
//! it is made (search for "Bailando:"). Functions validate their input and return
//! [`MetricsError`] instead of panicking: empty sets, mismatched lengths and non-finite
//! motion are all typed errors.
//!
//! ```
//! use evaluation::metrics::{fid, FeatureSet};
//! let a = FeatureSet::new(2, vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0]).unwrap();
//! let b = a.map(|x| x + 3.0).unwrap();
//! // A pure mean shift by d = (3, 3) gives |d|^2 = 18.
//! assert!((fid(&a, &b).unwrap() - 18.0).abs() < 1e-9);
//! ```

pub mod bas;
pub mod classic;
pub mod error;
pub mod feature_set;
pub mod features;
pub mod fid;
pub mod joints;
pub mod linalg;
pub mod physical;
pub mod retrieval;
pub mod table;

pub use bas::{bas, bas_from_channels, bas_from_speed};
pub use classic::{classic_scores, clip_features, diversity, ClassicFeatures, ClassicScores};
pub use error::MetricsError;
pub use feature_set::FeatureSet;
pub use features::{
    geometric_features, kinetic_features, FeatureConfig, GEOMETRIC_DIM, KINETIC_DIM,
};
pub use fid::{fid, frechet_distance, GaussianStats};
pub use joints::{joint_positions, JointPositions};
pub use physical::{foot_skating, ground_penetration, ContactConfig, FootSkate, Penetration};
pub use retrieval::{retrieval_scores, RetrievalScores};
pub use table::{metrics_table, MetricsRow, TestClip};
