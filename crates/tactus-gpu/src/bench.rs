//! Benchmark entry points (never timed tests).
