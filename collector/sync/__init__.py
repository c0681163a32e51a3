"""Synchronisation of ground truth and IMU, frames, gaps and resampling onto an exact grid."""
