"""Every file format: the residual contract, measured zenith delays, IMU recordings, the workflow's own files."""
