//! Point-cloud collision and emptiness checks (the GraspNet tools' model-free rules).
