//! Grasp non-maximum suppression with GraspNet semantics.
