//! Candidate I/O: GraspNet `.npy` and JSON.
